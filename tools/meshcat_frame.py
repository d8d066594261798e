"""Render one PNG frame of the humanoid in Meshcat (for the README).

Runs the humanoid loop of a scenario up to ``--time`` with a Meshcat visualizer
attached, so that the Meshcat scene holds the robot at that instant, writes the
scene as one static HTML page (``Meshcat.StaticHtml``) and screenshots it with
headless Chromium (software WebGL). ::

    python tools/meshcat_frame.py --scenario paper_comparison --time 1.35 \\
        --out docs/humanoid_replay.png [--html /tmp/frame.html]

Needs ``chromium`` on the PATH (``apt-get install -y chromium``).
"""
from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile

import numpy as np


def write_frame_html(scenario: str, t_frame: float, html: str, camera=None, target=None) -> None:
    from pydrake.geometry import StartMeshcat

    from drake_dcm.simulation.humanoid import run_humanoid
    from drake_dcm.config.load import load_scenario

    s = load_scenario(scenario)
    meshcat = StartMeshcat()
    log = run_humanoid(s, meshcat=meshcat, t_end=t_frame)
    # the visualizer publishes at 32 Hz: force a last publish of the final state
    com = log["com"][-1]
    meshcat.SetProperty("/Grid", "visible", False)
    meshcat.SetProperty("/Axes", "visible", False)
    meshcat.SetProperty("/Background", "top_color", [0.92, 0.94, 0.97])
    meshcat.SetProperty("/Background", "bottom_color", [0.70, 0.74, 0.80])
    tgt = np.array([com[0], com[1], 0.55]) if target is None else np.asarray(target, float)
    cam = tgt + np.array([1.0, -1.45, 0.25]) if camera is None else np.asarray(camera, float)
    meshcat.SetCameraPose(cam, tgt)
    with open(html, "w") as f:
        f.write(meshcat.StaticHtml())


def screenshot(html: str, png: str, size=(1200, 800), budget_ms: int = 8000,
               crop_top: int = 24) -> None:
    """Headless-Chromium screenshot of ``html``; the top ``crop_top`` pixels (Meshcat's
    "Open Controls" bar) are cut off (the window is that much taller)."""
    exe = shutil.which("chromium") or shutil.which("chromium-browser") or shutil.which("google-chrome")
    if exe is None:
        sys.exit("chromium not found (apt-get install -y chromium)")
    with tempfile.TemporaryDirectory() as profile:
        cmd = [exe, "--headless", "--no-sandbox", "--disable-gpu",
               "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
               "--disable-background-networking", "--disable-component-update",
               "--no-first-run", f"--user-data-dir={profile}", "--hide-scrollbars",
               f"--virtual-time-budget={budget_ms}",
               f"--window-size={size[0]},{size[1] + crop_top}",
               f"--screenshot={os.path.abspath(png)}", "file://" + os.path.abspath(html)]
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                       timeout=120)
    if crop_top > 0:
        import matplotlib.image as mpimg
        img = mpimg.imread(png)
        mpimg.imsave(png, img[crop_top:])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="paper_comparison")
    ap.add_argument("--time", type=float, default=1.35, help="simulated time of the frame [s]")
    ap.add_argument("--out", default="docs/humanoid_replay.png")
    ap.add_argument("--html", help="keep the static Meshcat page here")
    ap.add_argument("--camera", type=float, nargs=3, help="camera position (world)")
    ap.add_argument("--target", type=float, nargs=3, help="camera target (world)")
    ap.add_argument("--size", type=int, nargs=2, default=(1200, 800))
    a = ap.parse_args(argv)
    os.makedirs(os.path.dirname(os.path.abspath(a.out)), exist_ok=True)
    html = a.html or os.path.join(tempfile.mkdtemp(), "frame.html")
    write_frame_html(a.scenario, a.time, html, a.camera, a.target)
    screenshot(html, a.out, tuple(a.size))
    print(f"wrote {a.out} (scene: {html})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

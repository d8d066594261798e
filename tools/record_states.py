"""Record a closed-loop (t, com_state) sequence at the MPC tick times, for offline replays.

    .venv/bin/python tools/record_states.py paper_comparison out.npz [--push FX,FY]
"""
import argparse

import numpy as np

from drake_dcm.apps.bench import record_states
from drake_dcm.config.load import load_scenario


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("scenario")
    p.add_argument("out")
    p.add_argument("--push", help="push force FX,FY in N")
    a = p.parse_args()
    s = load_scenario(a.scenario)
    if a.push:
        s.push.force = [float(v) for v in a.push.split(",")]
    t, x = record_states(s)
    np.savez(a.out, t=t, com_state=x)
    print(f"{len(t)} ticks -> {a.out}")


if __name__ == "__main__":
    main()

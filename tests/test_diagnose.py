"""`drake-dcm diagnose LOG` on the log of `drake-dcm simulate --model humanoid --log`: the
divergences in time order, the first one at or after the push named, each event at the
time the log itself shows; a bad LOG is one line and exit status 2."""
import contextlib
import io
import json

import numpy as np
import pytest

from drake_dcm.apps.cli import main
from drake_dcm.evaluation.diagnosis import THRESHOLDS


def _run(argv):
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        code = main(argv)
    return code, out.getvalue()


@pytest.fixture(scope="module")
def pushed(tmp_path_factory):
    """A humanoid pushed 1200 N sideways 0.1 s into the first swing: it falls within a
    second (a short run)."""
    path = tmp_path_factory.mktemp("diagnose") / "run.npz"
    code, out = _run(["simulate", "paper_comparison", "--model", "humanoid", "--push", "0,1200",
                      "--push-start", "1.1", "--log", str(path), "--json"])
    assert code == 0
    return path, json.loads(out)


def _first_held(t, above, hold):
    """First sample of the first run of ``above`` lasting ``hold`` (the log's own view)."""
    dt = float(np.median(np.diff(t)))
    need = max(1, int(round(hold / dt)))
    run = 0
    for i, a in enumerate(above):
        run = run + 1 if a else 0
        if run >= need:
            return i - need + 1
    return None


def test_diagnose_names_the_first_divergence_after_the_push(pushed, tmp_path):
    path, sm = pushed
    assert sm["recovered"] is False and sm["fell_at"] is not None
    code, out = _run(["diagnose", str(path), "--json", "--plot", str(tmp_path / "d.png")])
    assert code == 0
    d = json.loads(out)
    assert (tmp_path / "d.png").stat().st_size > 0
    events = d["events"]
    times = [e["t"] for e in events]
    assert times == sorted(times) and len(events) >= 3
    # the first divergence is the first event at or after the push
    push = d["push_start"]
    assert push == pytest.approx(1.1)
    first = d["first"]
    assert first == next(e for e in events if e["t"] >= push - 1e-9)
    assert push - 1e-9 <= first["t"] < sm["fell_at"]
    # the fall is the last event, at the run's fall time
    assert events[-1]["channel"] == "fall"
    assert events[-1]["t"] == pytest.approx(sm["fell_at"])
    # the DCM event where the log shows the DCM leaving the MPC's plan
    log = dict(np.load(path))
    t = log["t"]
    k = np.clip(np.searchsorted(log["mpc_t"], t, side="right") - 1, 0, None)
    off = np.linalg.norm(log["dcm"][:, :2] - log["mpc_desired_dcm"][k, :2], axis=1)
    i = _first_held(t, (off > THRESHOLDS["dcm"]) & (t > 0.1), 0.02)
    assert i is not None, "the pushed run's DCM never left the plan"
    dcm = [e for e in events if e["channel"] == "dcm"]
    assert len(dcm) == 1 and dcm[0]["t"] == pytest.approx(t[i])
    # the push on the torso, above the CoM: an angular impulse of |F| dt times its lever
    # (the torso's CoM 0.2 .. 0.8 m above the whole body's)
    impulse = 1200.0 * 0.1
    assert 0.2 * impulse < d["summary"]["push_angular_impulse"] < 0.8 * impulse
    # the text names the same one
    code, text = _run(["diagnose", str(path)])
    assert code == 0
    assert f"first divergence (*): {first['what']} at {first['t']:.3f} s" in text


def test_a_push_through_the_com_has_no_angular_impulse(pushed, tmp_path):
    """The log says where the robot was pushed (``push.point``): pushed through its CoM
    the push gives no angular impulse, and the log of the torso push says ``torso``."""
    path, _ = pushed
    log = dict(np.load(path))
    assert str(log["push_point"]) == "torso"
    log["push_point"] = np.array("com")
    com = tmp_path / "com.npz"
    np.savez(com, **log)
    code, out = _run(["diagnose", str(com), "--json"])
    assert code == 0
    assert json.loads(out)["summary"]["push_angular_impulse"] == 0.0


def test_diagnose_bad_log(tmp_path, capsys):
    """A missing file, a file that is no .npz, and a LIPM log (no humanoid keys): one line
    naming the problem, exit status 2."""
    bad = tmp_path / "bad.npz"
    bad.write_text("not a log")
    lipm = tmp_path / "lipm.npz"
    np.savez(lipm, t=np.zeros(3), com=np.zeros((3, 2)))
    for path, what in ((tmp_path / "none.npz", "no such file"), (bad, "not a run log"),
                       (lipm, "the log has no")):
        code, _ = _run(["diagnose", str(path)])
        err = capsys.readouterr().err
        assert code == 2
        assert err.count("\n") == 1 and err.startswith("drake-dcm: error: diagnose:"), err
        assert what in err and "Traceback" not in err

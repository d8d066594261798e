"""``drake-dcm compare-logs A.npz B.npz``: how far two runs' CoM paths are apart at the
footstep touchdowns of the plan (e.g. the in-process humanoid run of ``simulate --log``
against the two-process LCM run of ``robot-sim --log``).

Both logs need ``t`` (s) and ``com`` (n, 3); the CoM of each is linearly interpolated
at every touchdown time of the scenario's plan (and at the end of the shorter run).
Prints one line per touchdown and the maximum horizontal distance; ``--json`` prints
one object instead. ``--robot`` and ``--set`` take the runs' settings (the plan's timing
gives the touchdowns). Exit 0, or 2 on a bad file or setting.
"""
from __future__ import annotations

import json

import numpy as np

from drake_dcm.errors import UserError


def com_at(log: dict, times: np.ndarray) -> np.ndarray:
    """Horizontal CoM (len(times), 2) of a log at ``times``; NaN outside the log."""
    t, com = np.asarray(log["t"], float), np.asarray(log["com"], float)
    out = np.full((len(times), 2), np.nan)
    inside = (times >= t[0]) & (times <= t[-1])
    for ax in range(2):
        out[inside, ax] = np.interp(times[inside], t, com[:, ax])
    return out


def compare(a: dict, b: dict, plan) -> dict:
    t_end = min(float(np.asarray(a["t"])[-1]), float(np.asarray(b["t"])[-1]))
    times = np.array([*plan.touchdown[plan.touchdown <= t_end], t_end])
    d = np.linalg.norm(com_at(a, times) - com_at(b, times), axis=1)
    return dict(times_s=times.tolist(), distance_m=d.tolist(),
                max_touchdown_distance_m=float(np.nanmax(d[:-1])) if len(d) > 1 else None,
                end_distance_m=float(d[-1]))


def _load(path):
    try:
        with np.load(path) as z:
            log = {k: z[k] for k in ("t", "com")}
    except FileNotFoundError:
        raise UserError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise UserError(f"{path}: a folder, not a run log") from None
    except (OSError, ValueError, KeyError, AttributeError, TypeError) as e:  # (.npy: no archive)
        raise UserError(f"{path}: not a run log with 't' and 'com' ({type(e).__name__})")
    if log["t"].ndim != 1 or log["com"].shape != (len(log["t"]), 3) or len(log["t"]) < 2:
        raise UserError(f"{path}: 't' and 'com' do not match (shapes {log['t'].shape}, "
                        f"{log['com'].shape})")
    return log


def cmd_compare(args) -> int:
    from drake_dcm.apps.common import scenario_with_overrides
    from drake_dcm.config.humanoid import humanoid_scenario
    from drake_dcm.model.gait import FootstepPlan
    a, b = _load(args.a), _load(args.b)
    # (the runs' settings: a --set that moves the plan's timing moves the touchdowns)
    s = scenario_with_overrides(args)
    plan = FootstepPlan.from_scenario(humanoid_scenario(s)[0])
    r = compare(a, b, plan)
    if args.json:
        print(json.dumps(r))
        return 0
    for t, d in zip(r["times_s"][:-1], r["distance_m"][:-1]):
        print(f"touchdown t = {t:6.3f} s: CoM {100 * d:6.2f} cm apart")
    print(f"end       t = {r['times_s'][-1]:6.3f} s: CoM {100 * r['end_distance_m']:6.2f} cm apart")
    if r["max_touchdown_distance_m"] is not None:
        print(f"max at a touchdown: {100 * r['max_touchdown_distance_m']:.2f} cm")
    return 0


def add_parser(sub):
    from drake_dcm.apps.common import add_robot_argument, add_set_argument
    p = sub.add_parser("compare-logs", help="CoM distance of two runs at the plan's touchdowns")
    p.add_argument("a", help="run log (.npz with t, com)")
    p.add_argument("b", help="run log (.npz with t, com)")
    p.add_argument("--scenario", default="paper_fig2", help="scenario whose plan gives the touchdowns")
    add_robot_argument(p)
    add_set_argument(p)
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_compare)
    return p

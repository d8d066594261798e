"""`drake-dcm bench --timing`: the MPC tick with step timing against the same tick with
the plan's timing, in one run.

Records (t, com_state) at the tick times of a closed-loop LIPM run of the scenario in
its mode with timing (``cop+steps+timing`` or ``cop+steps+cmp+timing``, with the
scenario's push), then replays the same ticks through :class:`~drake_dcm.mpc.tick.MpcTick`
in the mode without timing and in the mode with it, per horizon N, and prints the wall
time per tick (median, p99, max), the ticks that solved candidate timelines (each one QP
per candidate, :mod:`drake_dcm.mpc.timing`) with their median, and the ratio of the
medians. The two replays alternate tick by tick, so a change of the machine's load
affects both alike.
"""
from __future__ import annotations

import time

import numpy as np

from drake_dcm.errors import UserError
from drake_dcm.evaluation.stats import summary_stats


def modes_of(mode: str) -> tuple[str, str]:
    """(the mode without timing, the mode with it) for a mode with step adjustment."""
    base = mode.replace("+timing", "")
    if "steps" not in base:
        raise UserError(f"mpc.mode: step timing needs step adjustment, got {mode!r} "
                        "(use cop+steps or cop+steps+cmp)")
    return base, base + "+timing"


def replay_pair(s_fixed, s_timed, times, states) -> dict:
    """Both modes' tick times (us) over the same recorded ticks, alternating."""
    from drake_dcm.mpc.tick import MpcTick
    ticks = [MpcTick(s_fixed), MpcTick(s_timed)]
    st = [t.initial_state() for t in ticks]
    us = [[], []]
    searched = []
    for t, x in zip(times, states):
        for i, tick in enumerate(ticks):
            before = st[i].searches
            t0 = time.perf_counter()
            st[i], _ = tick.step(st[i], float(t), x)
            us[i].append((time.perf_counter() - t0) * 1e6)
            if i == 1:
                searched.append(st[i].searches > before)
    fixed, timed = np.array(us[0]), np.array(us[1])
    searched = np.array(searched, dtype=bool)
    return dict(N=ticks[0].builder.N, ticks=len(times), fixed_us=summary_stats(fixed),
                timed_us=summary_stats(timed), searched_ticks=int(searched.sum()),
                searched_us=summary_stats(timed[searched]) if searched.any() else None,
                ratio_median=float(np.median(timed) / np.median(fixed)),
                failures=(st[0].failures, st[1].failures))


def run(s, horizons, n_ticks: int, configure) -> list[dict]:
    """The table of the module docstring; ``configure(s, N, m)``: the scenario at horizon
    N with m preview steps (:func:`drake_dcm.apps.bench.configure`)."""
    from drake_dcm.apps.bench_controller import record_lipm_states
    base, timed = modes_of(s.mpc.mode)
    s_rec = configure(s, s.mpc.horizon_samples, s.mpc.preview_steps)
    s_rec.mpc.mode = timed
    times, states = record_lipm_states(s_rec)
    start = int(max(0, min(len(times) - n_ticks, round((s.push.start - 0.5) / s.mpc.period))))
    sel = slice(start, start + n_ticks)
    times, states = times[sel], states[sel]
    print(f"bench --timing {s.name}: {len(times)} ticks t = {times[0]:.2f}..{times[-1]:.2f} s "
          f"recorded in {timed} (push {s.push.force} N at {s.push.start} s)")
    hdr = (f"{'N':>4} | {base + ' us: median':>26} {'p99':>7} {'max':>7} | "
           f"{timed + ' us: median':>33} {'p99':>7} {'max':>7} | {'ratio':>5} | "
           f"{'searched':>8} {'median':>7} | {'failures':>9}")
    print(hdr)
    print("-" * len(hdr))
    rows = []
    for N in horizons:
        fx, tm = configure(s, N, s.mpc.preview_steps), configure(s, N, s.mpc.preview_steps)
        fx.mpc.mode, tm.mpc.mode = base, timed
        r = replay_pair(fx, tm, times, states)
        rows.append(r)
        f, t = r["fixed_us"], r["timed_us"]
        sm = r["searched_us"]["median"] if r["searched_us"] else float("nan")
        print(f"{N:>4} | {f['median']:>26.0f} {f['p99']:>7.0f} {f['max']:>7.0f} | "
              f"{t['median']:>33.0f} {t['p99']:>7.0f} {t['max']:>7.0f} | "
              f"{r['ratio_median']:>4.2f}x | {r['searched_ticks']:>8d} {sm:>7.0f} | "
              f"{r['failures'][0]:>4d} {r['failures'][1]:>4d}", flush=True)
    print("searched: ticks of the timing mode that solved candidate timelines, and their "
          "median (us)")
    return rows

"""The per-sample reference builder of a tick's data: the naive counterpart of
:meth:`drake_dcm.mpc.problem.ProblemBuilder.build`.

:func:`build_reference` forms every number of :class:`~drake_dcm.mpc.problem.TickData`
(eqs. 4, 8, 11, 14, 15) with one call of the plan's queries per sample, as the
equations read. ``drake-dcm bench`` times it with the condensed QP of
:mod:`drake_dcm.mpc.condensed` as the naive reference of the fast tick, and the tests
check the vectorised builder against it.
"""
from __future__ import annotations

import numpy as np

from drake_dcm.model.dynamics import discretize
from drake_dcm.mpc.problem import FREE, ProblemBuilder, TickData, hull_rows


def build_reference(builder: ProblemBuilder, t: float, psi0: np.ndarray, footholds: np.ndarray,
                    estimate: np.ndarray | None = None) -> TickData:
    """:meth:`ProblemBuilder.build` (without ``tp``) sample by sample, from the plan's
    queries (slow: Python loops over the samples)."""
    plan, N, m = builder.plan, builder.N, builder.m
    times = t + builder.offsets
    mid = times[:-1] + 0.5 * builder.Tk
    h = builder.height
    Ad, Bd = discretize(builder.Tk, h.omega(mid), h.omega_dot(mid), h.zdd(mid), h.g)
    landed = builder.touchdowns_before(t)
    nf = len(plan.sides)
    slot_of = np.full(nf, FREE, dtype=int)
    slot_step = np.full(m, -1, dtype=int)
    slot_fixed = np.zeros((m, 2))
    slot_nominal = np.zeros((m, 2))
    for i in range(m):
        j = landed + i
        if j < plan.n_steps:
            slot_step[i] = j
            slot_of[2 + j] = i
            slot_nominal[i] = plan.nominal[2 + j]
            slot_fixed[i] = np.nan if builder.steps_on else footholds[2 + j]
    est = footholds if estimate is None else estimate

    def affine(weights):
        const, coef = np.zeros(2), np.zeros(m)
        for f, w in weights.items():
            if slot_of[f] >= 0:
                coef[slot_of[f]] += w
            else:
                const += w * footholds[f]
        return const, coef

    r0 = np.zeros((N + 1, 2))
    Rw = np.zeros((N + 1, m))
    for k, tk in enumerate(times):
        r0[k], Rw[k] = affine(plan.cop_reference_weights(tk))
    # DCM reference: exact backward recursion of eq. (4) driven by cop_ref, xi_ref_N = cop_ref_N.
    E = Ad[:, 0, 0]                      # e^{a T}
    F = -Bd[:, 0, 1]                     # (e^{aT} - 1 - aT)/a
    xr = np.zeros((N + 1, 2))
    Xr = np.zeros((N + 1, m))
    xr[N], Xr[N] = r0[N], Rw[N]
    for k in range(N - 1, -1, -1):
        v1 = (r0[k + 1] - r0[k]) / builder.Tk[k]
        V1 = (Rw[k + 1] - Rw[k]) / builder.Tk[k]
        xr[k] = (xr[k + 1] + r0[k] * (E[k] - 1.0) + v1 * F[k]) / E[k]
        Xr[k] = (Xr[k + 1] + Rw[k] * (E[k] - 1.0) + V1 * F[k]) / E[k]
    half = plan.foot_half
    lo = np.zeros((N, 2)); hi = np.zeros((N, 2))
    lo_slot = np.full((N, 2), FREE, dtype=int); hi_slot = np.full((N, 2), FREE, dtype=int)
    for k in range(N):
        sup = plan.support(times[k + 1])
        for ax in range(2):
            vals = [est[f][ax] for f in sup]
            f_lo, f_hi = sup[int(np.argmin(vals))], sup[int(np.argmax(vals))]
            for f, bound, slots, sign in ((f_lo, lo, lo_slot, -1.0), (f_hi, hi, hi_slot, 1.0)):
                bound[k, ax] = sign * half[ax]
                if slot_of[f] >= 0:
                    slots[k, ax] = slot_of[f]
                else:
                    bound[k, ax] += footholds[f][ax]
    sups = np.array([[plan.support(tk)[0], plan.support(tk)[-1]] for tk in times[1:builder.K + 1]],
                    dtype=int)
    hull = hull_rows(sups, np.asarray(est, dtype=float), footholds, slot_of, half, m)
    sl = builder.sl
    reach_prev_slot = np.full(m, FREE, dtype=int)
    reach_prev = np.zeros((m, 2))
    reach_lo = np.full((m, 2), -np.inf)
    reach_hi = np.full((m, 2), np.inf)
    touchdown_k = np.full(m, -1, dtype=int)
    for i in range(m):
        j = slot_step[i]
        if j < 0:
            continue
        prev = plan.stance_foothold_before(j)
        if slot_of[prev] >= 0:
            reach_prev_slot[i] = slot_of[prev]
        else:
            reach_prev[i] = footholds[prev]
        left = plan.sides[2 + j] == "left"
        reach_lo[i] = [-sl.max_backward, sl.min_width if left else -sl.max_width]
        reach_hi[i] = [sl.max_forward, sl.max_width if left else -sl.min_width]
        td = plan.touchdown[j]
        if td <= times[-1]:
            touchdown_k[i] = max(1, int(np.argmin(np.abs(times - td))))
    r = builder.s.robot
    return TickData(
        t=t, Tk=builder.Tk, times=times, Ad=Ad, Bd=Bd, psi0=np.asarray(psi0, dtype=float),
        slot_step=slot_step, slot_fixed=slot_fixed, slot_nominal=slot_nominal,
        r0=r0, Rw=Rw, xr0=xr[1:], Xw=Xr[1:], lo=lo, lo_slot=lo_slot, hi=hi, hi_slot=hi_slot,
        reach_prev_slot=reach_prev_slot, reach_prev=reach_prev, reach_lo=reach_lo,
        reach_hi=reach_hi, touchdown_k=touchdown_k, com_distance=sl.com_distance,
        hd_max=(r.hdot_max / builder.mg) if builder.cmp_on else 0.0,
        h_max=(r.h_max / builder.mg) if builder.cmp_on else 0.0,
        hard_terminal=builder.s.mpc.terminal == "hard",
        hull_n=hull[0], hull_w=hull[1], hull_lo=hull[2], hull_hi=hull[3])

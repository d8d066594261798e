"""Everything one MPC tick needs, as numbers: the data of eqs. (8)-(15) at time t.

Both QP formulations (the sparse one in :mod:`drake_dcm.mpc.sparse_qp` and the condensed
oracle in :mod:`drake_dcm.mpc.condensed`) are built from one :class:`TickData`,
so they solve exactly the same problem.

Footsteps that have not touched down yet and fall within the preview are the
decision variables p_1..p_m ("slots", eq. 11). The CoP reference, the DCM
reference and the support bounds are affine in them:

    cop_ref_k = r0_k + Rw_k . p        (eq. 11, with DSP ramps as fractional weights)
    xi_ref_k  = xr0_k + Xw_k . p       (backward DCM recursion from cop_ref_N)
    lo_k <= cop_k - p_{s(k)} <= hi_k   (support polygon, per axis; eq. 14)

On uneven terrain (a plan with footholds on surfaces smaller than the foot, or with
footstep regions) two more bounds apply: the CoP stays on the surface of a slot's
foothold, cop_lo_k <= cop_k <= cop_hi_k (with the relative bound above this is the
part of the foot on the surface), and each slot stays in its footstep's region,
region_lo_i <= p_i <= region_hi_i, on top of the reach limits. A foothold on a surface
smaller than the foot on both axes (a stone) has the centre of the stone's support as its
CoP reference, a constant: the foot covers the stone wherever it is placed on it.
"""
from __future__ import annotations

import copy
import dataclasses as dc
import math

import numpy as np

from drake_dcm.model.dynamics import discretize
from drake_dcm.model.gait import FootstepPlan
from drake_dcm.model.height import HeightPlan
from drake_dcm.model.terrain import support_rectangle
from drake_dcm.config.scenario import Scenario

FREE = -1


def hull_samples(Tk: np.ndarray, hull_time: float) -> int:
    """Number of leading samples (1..K) that carry the DSP hull edges: those within
    ``hull_time`` (``mpc.hull_time``) of the tick. The edges couple the two axes, which
    doubles the band of the KKT system factorised every tick, so they are enforced
    only as far ahead as the next double support; further out the per-axis support box
    of eq. (14) alone applies."""
    ends = np.cumsum(np.asarray(Tk, dtype=float))
    return int(max(1, np.searchsorted(ends, hull_time + 1e-9, side="right")))


@dc.dataclass
class TickData:
    t: float
    Tk: np.ndarray            # (N,) interval lengths
    times: np.ndarray         # (N+1,) sample times, times[0] = t
    Ad: np.ndarray            # (N, 5, 5)
    Bd: np.ndarray            # (N, 5, 2)
    psi0: np.ndarray          # (2, 5) initial state per axis
    slot_step: np.ndarray     # (m,) footstep index per slot, -1 unused
    slot_fixed: np.ndarray    # (m, 2) fixed value where the slot may not move, NaN where free
    slot_nominal: np.ndarray  # (m, 2) planned position (step-adjustment cost reference)
    r0: np.ndarray            # (N+1, 2)
    Rw: np.ndarray            # (N+1, m)
    xr0: np.ndarray           # (N, 2) for samples 1..N
    Xw: np.ndarray            # (N, m)
    lo: np.ndarray            # (N, 2) support lower bound constant, samples 1..N
    lo_slot: np.ndarray       # (N, 2) slot whose position adds to lo, -1 none
    hi: np.ndarray
    hi_slot: np.ndarray
    reach_prev_slot: np.ndarray   # (m,) slot of the foot stepped from, -1 fixed
    reach_prev: np.ndarray        # (m, 2) fixed position of that foot
    reach_lo: np.ndarray          # (m, 2) bounds on p_i - p_prev
    reach_hi: np.ndarray
    touchdown_k: np.ndarray       # (m,) sample index of the touchdown, -1 beyond horizon
    com_distance: float           # eq. (15) bound l
    hd_max: float                 # scaled |hd| bound (0 when the CMP is off)
    h_max: float                  # scaled |H| bound
    hard_terminal: bool = False   # eq. (14) as hard equalities instead of a penalty
    # Set where a tick's data repeat but for psi0 (same time, same footholds): an MPC may
    # memoise what it derives from them under it (see MpcTick).
    key: tuple | None = None
    # DSP hull edges (they couple the axes), samples 1..K (K = hull_samples(Tk)):
    # hull_lo <= n . cop - hull_w . p <= hull_hi
    hull_n: np.ndarray | None = None    # (K, 2) unit normal of the feet's connecting edge, 0 in SSP
    hull_w: np.ndarray | None = None    # (K, m, 2) slot coefficients
    hull_lo: np.ndarray | None = None   # (K,)
    hull_hi: np.ndarray | None = None
    # Uneven terrain (None without): absolute CoP bounds of samples 1..N where the bounding
    # foot is a slot on a bounded surface (+-inf elsewhere), and the slots' regions.
    cop_lo: np.ndarray | None = None    # (N, 2)
    cop_hi: np.ndarray | None = None
    region_lo: np.ndarray | None = None     # (m, 2)
    region_hi: np.ndarray | None = None
    # (2, m) per axis: whether the slot is a decision variable (used, and not fixed), and
    # its fixed value (0 where unused, NaN where free)
    slot_free: np.ndarray = dc.field(init=False, repr=False)
    slot_value: np.ndarray = dc.field(init=False, repr=False)

    def __post_init__(self):
        used = (self.slot_step >= 0)[None, :]
        self.slot_free = used & np.isnan(self.slot_fixed.T)
        self.slot_value = np.where(used, self.slot_fixed.T, 0.0)

    @property
    def N(self):
        return self.Tk.size

    def with_psi0(self, psi0) -> "TickData":
        """The same tick from another initial state (the other arrays shared, not copied)."""
        out = copy.copy(self)
        out.psi0 = np.asarray(psi0, dtype=float)
        return out

    @property
    def m(self):
        return self.slot_step.size


def dsp_groups(sup) -> list[tuple[int, int, int, int]]:
    """The runs of consecutive samples with the same two-foot support:
    [(first, stop, foot0, foot1)], from the (K, 2) support feet of the samples."""
    sup = np.asarray(sup)
    dsp = sup[:, 0] != sup[:, 1]
    change = np.flatnonzero(np.any(np.diff(sup, axis=0) != 0, axis=1)) + 1
    starts = np.concatenate([[0], change])
    stops = np.concatenate([change, [len(sup)]])
    return [(int(a), int(b), int(sup[a, 0]), int(sup[a, 1]))
            for a, b in zip(starts, stops) if dsp[a]]


def hull_rows(sup, est, footholds, slot_of, half, m, groups=None):
    """The two edges a double-support hull adds to the per-axis box (eq. 14 in 2-D).

    The hull of two equal axis-aligned rectangles centred at A and B is the box of
    both cut by |n . (c - (A + B)/2)| <= hx |n_x| + hy |n_y|, with n the unit normal
    of B - A. n is taken from the current estimate of the feet (a footstep slot may
    move a little during the tick), and the row stays linear in the slots.
    ``groups``: :func:`dsp_groups` of ``sup`` (computed when not given); the rows of a
    group share one normal, so the work is per double support, not per sample."""
    N = len(sup)
    n = np.zeros((N, 2))
    w = np.zeros((N, m, 2))
    lo = np.full(N, -np.inf)
    hi = np.full(N, np.inf)
    hx, hy = float(half[0]), float(half[1])
    groups = dsp_groups(sup) if groups is None else groups
    if not groups:
        return n, w, lo, hi
    # Plain floats: a handful of numbers per double support (numpy scalars cost more).
    E, F, slot = est.tolist(), footholds.tolist(), np.asarray(slot_of).tolist()
    for a, b, f0, f1 in groups:
        dx, dy = E[f1][0] - E[f0][0], E[f1][1] - E[f0][1]
        norm = math.hypot(dx, dy)
        if not norm > 1e-6:
            continue
        nx, ny = -dy / norm, dx / norm
        n[a:b, 0], n[a:b, 1] = nx, ny
        c = 0.0
        for f in (f0, f1):
            sf = slot[f]
            if sf >= 0:     # (the two feet of a double support are different slots)
                w[a:b, sf, 0], w[a:b, sf, 1] = 0.5 * nx, 0.5 * ny
            else:
                c += 0.5 * (nx * F[f][0] + ny * F[f][1])
        sw = abs(nx) * hx + abs(ny) * hy
        lo[a:b] = c - sw
        hi[a:b] = c + sw
    return n, w, lo, hi


def hull_rows_clipped(sup, est, footholds, slot_of, plan, m, groups=None):
    """:func:`hull_rows` for feet whose support is clipped to their surfaces (stones,
    treads; ``plan.patch``). A foot on a bounded surface contributes its patch at its
    current estimate, as a constant (on a stone smaller than the foot the patch is the
    stone whatever the foot's position); a foot on the floor its centred patch, linear
    in its slot. The band's width is that of the smaller patch per axis, so the edges
    bound the hull of the two patches shrunk to a common size."""
    N = len(sup)
    n = np.zeros((N, 2))
    w = np.zeros((N, m, 2))
    lo = np.full(N, -np.inf)
    hi = np.full(N, np.inf)
    groups = dsp_groups(sup) if groups is None else groups
    half = np.asarray(plan.foot_half, dtype=float)
    for a, b, f0, f1 in groups:
        d = est[f1] - est[f0]
        norm = math.hypot(d[0], d[1])
        if not norm > 1e-6:
            continue
        nv = np.array([-d[1], d[0]]) / norm
        n[a:b] = nv
        c, hmin = 0.0, half.copy()
        for f in (f0, f1):
            sf = slot_of[f]
            sfc = plan.surfaces[f]
            if sfc is not None and sfc.bounded:
                plo, phi = plan.patch(f, est[f] if sf >= 0 else footholds[f])
                c += 0.5 * float(nv @ (0.5 * (plo + phi)))
                hmin = np.minimum(hmin, 0.5 * (phi - plo))
            elif sf >= 0:
                w[a:b, sf] = 0.5 * nv
            else:
                c += 0.5 * float(nv @ footholds[f])
        sw = abs(nv[0]) * hmin[0] + abs(nv[1]) * hmin[1]
        lo[a:b] = c - sw
        hi[a:b] = c + sw
    return n, w, lo, hi


# Ticks memoised by ProblemBuilder.time_part: about 40 s at 100 Hz (3 kB a tick); 10 s when
# the height changes, since each tick then holds its own discretisation (31 kB).
TIME_MEMO, TIME_MEMO_VARYING_HEIGHT = 4096, 1024


class ProblemBuilder:
    """Builds :class:`TickData` for a scenario's plan, height plan and mode.

    Holds only functions of the plan: per-phase tables, and memos of what a tick needs
    that depends on its time alone (:meth:`time_part`) or on the number of landed
    footsteps."""

    def __init__(self, s: Scenario, plan: FootstepPlan, height: HeightPlan):
        self.s, self.plan, self.height = s, plan, height
        mpc = s.mpc
        self.N, self.m = mpc.horizon_samples, mpc.preview_steps
        self.mode = mpc.mode
        self.steps_on = "steps" in mpc.mode
        self.cmp_on = "cmp" in mpc.mode
        horizon = mpc.horizon_time or mpc.preview_steps * (plan.ssp + plan.middle_dsp)
        horizon = max(horizon, mpc.period * mpc.horizon_samples)
        rest = (horizon - mpc.period) / (self.N - 1)
        # First interval = the control tick, so the first planned ramp is what is applied.
        self.Tk = np.concatenate([[mpc.period], np.full(self.N - 1, rest)])
        self.offsets = np.concatenate([[0.0], np.cumsum(self.Tk)])
        self.mg = s.robot.mass * height.g
        self.K = hull_samples(self.Tk, mpc.hull_time)
        sl = mpc.step_limits
        self.sl = sl
        self._tables()

    def touchdowns_before(self, t: float) -> int:
        return int(np.searchsorted(self.plan.touchdown, t + 1e-9, side="right"))

    # ---------------------------------------------------------------- vectorised build
    def retimed(self, plan: FootstepPlan) -> "ProblemBuilder":
        """The builder of the same problem on ``plan``, the same footholds on another
        timeline (:meth:`FootstepPlan.with_timing`): the tables of the timeline are
        rebuilt, the rest (the discretisation, the reach and terrain tables) shared."""
        out = copy.copy(self)
        out.plan = plan
        out._phase_tables()
        return out

    def _phase_tables(self):
        """The tables of the plan's timeline, and the memos that depend on it."""
        plan = self.plan
        nf = len(plan.sides)
        nph = len(plan.phases)
        self._ph_t0 = np.array([p.t0 for p in plan.phases])
        self._ph_t1 = np.array([p.t1 for p in plan.phases])
        self._ph_from = np.zeros((nph, nf))
        self._ph_to = np.zeros((nph, nf))
        self._ph_sup = np.zeros((nph, 2), dtype=int)
        for i, p in enumerate(plan.phases):
            for idx, wt in p.ref_from:
                self._ph_from[i, idx] += wt
            for idx, wt in p.ref_to:
                self._ph_to[i, idx] += wt
            self._ph_sup[i] = (p.support[0], p.support[-1])
        self._nf = nf
        self._slot_cache = {}
        self._time_memo = {}
        self._time_last = (None, None)

    def _tables(self):
        """Per-phase tables of the plan, so that a tick needs no per-sample Python calls."""
        plan = self.plan
        self._phase_tables()
        # Reach limits and stance foot of each footstep (depend only on the plan).
        sl = self.sl
        n = plan.n_steps
        self._step_prev = np.array([plan.stance_foothold_before(j) for j in range(n)], dtype=int)
        left = np.array([plan.sides[2 + j] == "left" for j in range(n)], dtype=bool)
        self._step_reach_lo = np.stack([np.full(n, -sl.max_backward),
                                        np.where(left, sl.min_width, -sl.max_width)], axis=1)
        self._step_reach_hi = np.stack([np.full(n, sl.max_forward),
                                        np.where(left, sl.max_width, -sl.min_width)], axis=1)
        self._discrete_cache = None
        if self.height.constant:
            h = self.height
            mid = self.offsets[:-1] + 0.5 * self.Tk
            self._discrete_cache = discretize(self.Tk, h.omega(mid), h.omega_dot(mid), h.zdd(mid), h.g)
        self._dcm_matrix = None
        if self._discrete_cache is not None:
            self._dcm_matrix = self._dcm_reference(*self._discrete_cache, self.Tk, np.eye(self.N + 1))
        self._time_memo_cap = TIME_MEMO if self.height.constant else TIME_MEMO_VARYING_HEIGHT
        half = np.asarray(plan.foot_half, dtype=float)[None, :]
        self._pm_half = np.stack((-half, half))          # (2, 1, 2): lower, upper edge
        self._pm_one = np.array([1.0, -1.0])[:, None, None]
        self._ax2 = np.arange(2)[None, :]
        # Uneven terrain: the surfaces of the footholds (+-inf: the floor) and the regions.
        self.clipped = plan.clipped
        self.terrain_rows = self.steps_on and (plan.clipped or plan.has_regions)
        self._terrain = plan.clipped or plan.has_regions
        if self._terrain:
            inf, mg = np.inf, plan.support_margin
            rects = [support_rectangle(sf, mg) if sf is not None and sf.bounded
                     else ((-inf, -inf), (inf, inf)) for sf in plan.surfaces]
            self._surf_lo = np.array([r[0] for r in rects], dtype=float)
            self._surf_hi = np.array([r[1] for r in rects], dtype=float)
        # A foothold on a surface smaller than its contact patch on both axes (a stone):
        # the CoP reference is the centre of the surface's support rectangle, wherever
        # the foot is on it (the foot covers what supports it), not the foot's centre.
        self._ref_const = self._ref_centre = None
        if plan.partial:
            lo_s, hi_s = self._surf_lo, self._surf_hi
            small = np.all(hi_s - lo_s < 2.0 * plan.foot_half - 1e-9, axis=1)
            if small.any():
                self._ref_const = small
                self._ref_centre = np.where(small[:, None], 0.5 * (lo_s + hi_s), 0.0)
        r = self.s.robot
        self._hd_max = (r.hdot_max / self.mg) if self.cmp_on else 0.0
        self._h_max = (r.h_max / self.mg) if self.cmp_on else 0.0
        self._hard = self.s.mpc.terminal == "hard"

    def _weights(self, times):
        """Per-foothold CoP-reference weights (len(times), n_footholds) and the phase index."""
        ph = np.searchsorted(self._ph_t0, times + 1e-9, side="right") - 1
        ph = np.maximum(ph, 0)
        t0, t1 = self._ph_t0[ph], self._ph_t1[ph]
        span = t1 - t0
        degenerate = span <= 0.0
        s = np.clip((times - t0) / np.where(degenerate, 1.0, span), 0.0, 1.0)
        s = np.where(degenerate, 1.0, s)[:, None]
        return (1.0 - s) * self._ph_from[ph] + s * self._ph_to[ph], ph

    @staticmethod
    def _dcm_factors(Ad, Bd, Tk):
        """What :meth:`_dcm_reference` needs of the discretisation: (E - 1, F, C, T_k)
        as columns, with E_k = Ad_k[xi, xi], F_k = -Bd_k[xi, cop_dot] and
        C_k = prod_{i>=k} 1/E_i (C_N = 1)."""
        N = Tk.size
        E = Ad[:, 0, 0]
        F = -Bd[:, 0, 1]
        C = np.ones(N + 1)
        C[:-1] = np.cumprod((1.0 / E)[::-1])[::-1]
        return (E - 1.0)[:, None], F[:, None], C, Tk[:, None]

    @staticmethod
    def _dcm_reference(Ad, Bd, Tk, R, factors=None):
        """The backward DCM recursion of eq. (4), exact for a piecewise-linear CoP
        reference, xi_k = (xi_{k+1} + b_k) / E_k with xi_N = R_N, for every column of
        R ((N+1, c), the reference at samples 0..N); returns samples 1..N, (N, c).
        ``factors``: :meth:`_dcm_factors` of (Ad, Bd, Tk), where the caller has them.

        Closed form: with C_k = prod_{i>=k} 1/E_i, xi_k = C_k (R_N + sum_{j>=k} b_j / C_{j+1})."""
        N = Tk.size
        Em1, F, C, Tc = factors if factors is not None else \
            ProblemBuilder._dcm_factors(Ad, Bd, Tk)
        b = R[:-1] * Em1 + ((R[1:] - R[:-1]) / Tc) * F
        S = np.zeros((N, R.shape[1]))
        S[:-1] = np.cumsum((b[1:] / C[2:, None])[::-1], axis=0)[::-1]
        return C[1:, None] * (R[N] + S)

    def _slot_tables(self, landed: int):
        """Everything of a tick that depends only on how many footsteps have landed."""
        hit = self._slot_cache.get(landed)
        if hit is not None:
            return hit
        plan, m, nf = self.plan, self.m, self._nf
        steps = landed + np.arange(m)
        used = steps < plan.n_steps
        slot_step = np.where(used, steps, -1)
        slot_of = np.full(nf, FREE, dtype=int)
        slot_of[2 + steps[used]] = np.nonzero(used)[0]
        slot_nominal = np.zeros((m, 2))
        slot_nominal[used] = plan.nominal[2 + steps[used]]
        is_slot = slot_of >= 0
        reach_prev_slot = np.full(m, FREE, dtype=int)
        reach_lo = np.full((m, 2), -np.inf)
        reach_hi = np.full((m, 2), np.inf)
        iu = np.nonzero(used)[0]
        j = slot_step[iu]
        prev = self._step_prev[j]
        reach_prev_slot[iu] = slot_of[prev]
        reach_lo[iu] = self._step_reach_lo[j]
        reach_hi[iu] = self._step_reach_hi[j]
        region_lo = np.full((m, 2), -np.inf)
        region_hi = np.full((m, 2), np.inf)
        region_lo[used] = plan.regions[2 + steps[used], 0]
        region_hi[used] = plan.regions[2 + steps[used], 1]
        hit = dict(used=used, slot_step=slot_step, slot_of=slot_of, slot_nominal=slot_nominal,
                   region_lo=region_lo, region_hi=region_hi,
                   fixed_idx=np.nonzero(~is_slot)[0],
                   slot_idx=np.nonzero(is_slot)[0], slot_cols=slot_of[is_slot],
                   reach_prev_slot=reach_prev_slot, reach_lo=reach_lo, reach_hi=reach_hi,
                   iu=iu, prev=prev, prev_fixed=(slot_of[prev] < 0)[:, None],
                   td=plan.touchdown[j], fixed_steps=2 + steps[used])
        self._slot_cache[landed] = hit
        return hit

    def time_part(self, t: float) -> dict:
        """Everything of a tick that depends only on its time, memoised per time.

        The plan is fixed, so the sample times, the slot assignment, the CoP- and
        DCM-reference weights of the slots (eqs. 4, 11), the support feet and the
        touchdown samples are functions of t alone; the controller's ticks fall on
        its period's grid, so a run (and every sweep case of one scenario) meets the
        same times again. :meth:`warm_up` fills the memo for a whole plan at start."""
        key = round(t * 1e9)
        hit = self._time_memo.get(key)
        if hit is None and self._time_last[0] == key:
            hit = self._time_last[1]      # a tick asks three times, memo full or not
        if hit is not None:
            return hit
        N, m = self.N, self.m
        times = t + self.offsets
        if self._discrete_cache is not None:
            Ad, Bd = self._discrete_cache
        else:
            mid = times[:-1] + 0.5 * self.Tk
            h = self.height
            Ad, Bd = discretize(self.Tk, h.omega(mid), h.omega_dot(mid), h.zdd(mid), h.g)
        T = self._slot_tables(self.touchdowns_before(t))
        W, ph = self._weights(times)
        # Only the fixed footholds the reference touches in this horizon (the plan may
        # hold many landed ones).
        wf = W[:, T["fixed_idx"]]
        touched = np.any(wf != 0.0, axis=0)
        Rw = np.zeros((N + 1, m))
        r_const = None
        if self._ref_const is None:
            Rw[:, T["slot_cols"]] = W[:, T["slot_idx"]]
        else:       # slots on stones: their reference is a constant (the stone's centre)
            si, sc = T["slot_idx"], T["slot_cols"]
            c = self._ref_const[si]
            Rw[:, sc[~c]] = W[:, si[~c]]
            r_const = W[:, si[c]] @ self._ref_centre[si[c]]
        factors = None if self._dcm_matrix is not None else \
            self._dcm_factors(Ad, Bd, self.Tk)
        Xw = self._dcm_matrix @ Rw if self._dcm_matrix is not None else \
            self._dcm_reference(Ad, Bd, self.Tk, Rw, factors)
        sup = self._ph_sup[ph[1:]]
        touchdown_k = np.full(m, -1, dtype=int)
        iu = T["iu"]
        if iu.size:
            td = T["td"]
            # nearest sample to each touchdown (ties to the earlier one), at least 1
            k = np.clip(np.searchsorted(times, td), 1, N)
            k = np.where(np.abs(times[k - 1] - td) <= np.abs(times[k] - td), k - 1, k)
            touchdown_k[iu] = np.where(td <= times[-1], np.maximum(k, 1), -1)
        # The height plan where the tick needs it (eq. 2 at t; the outputs at t + dt).
        h, dt = self.height, self.Tk[0]
        w1 = float(h.omega(t + dt))
        at_tick = dict(omega=float(h.omega(t)), c=h.g / (h.g + float(h.zdd(t + 0.5 * dt))),
                       z1=float(h.z(t + dt)), zd1=float(h.zd(t + dt)), w1=w1)
        hit = dict(times=times, Ad=Ad, Bd=Bd, dcm_factors=factors, T=T, Wf=wf[:, touched],
                   height=at_tick,
                   fixed_cols=T["fixed_idx"][touched], Rw=Rw, Xw=Xw, r_const=r_const,
                   sup=sup, groups=dsp_groups(sup[:self.K]), touchdown_k=touchdown_k)
        if len(self._time_memo) < self._time_memo_cap:
            self._time_memo[key] = hit
        self._time_last = (key, hit)
        return hit

    def discretisations(self):
        """The (Ad, Bd) of every memoised tick, in time order."""
        return [(hit["Ad"], hit["Bd"]) for _, hit in sorted(self._time_memo.items())]

    def warm_up(self, t_end: float) -> None:
        """Fill the :meth:`time_part` memo for the ticks 0, period, ... up to t_end."""
        period = float(self.s.mpc.period)
        for k in range(int(min(t_end / period + 1.0, self._time_memo_cap))):
            self.time_part(k * period)

    def build(self, t: float, psi0: np.ndarray, footholds: np.ndarray,
              estimate: np.ndarray | None = None, tp: dict | None = None) -> TickData:
        """``footholds`` (n, 2): current positions (landed ones are final); ``estimate``
        the latest solution's positions, used to order the feet in DSP bounds; ``tp``
        this tick's :meth:`time_part`, where the caller has it already.

        Vectorised over the samples; on flat ground equal (to round-off) to the
        per-sample :func:`drake_dcm.mpc.reference.build_reference` (which has no terrain
        bounds)."""
        m = self.m
        footholds = np.asarray(footholds, dtype=float)
        tp = tp or self.time_part(t)
        T = tp["T"]
        used, slot_of = T["used"], T["slot_of"]
        slot_fixed = np.zeros((m, 2))
        slot_fixed[used] = np.nan if self.steps_on else footholds[T["fixed_steps"]]
        est = footholds if estimate is None else np.asarray(estimate, dtype=float)
        # CoP and DCM references: r0, xr0 from the fixed footholds, Rw, Xw (slots) per time.
        if self._ref_const is None:
            r0 = tp["Wf"] @ footholds[tp["fixed_cols"]]
        else:
            fc = tp["fixed_cols"]
            ref = np.where(self._ref_const[fc, None], self._ref_centre[fc], footholds[fc])
            r0 = tp["Wf"] @ ref + tp["r_const"]
        if self._dcm_matrix is not None:
            xr0 = self._dcm_matrix @ r0
        else:
            xr0 = self._dcm_reference(tp["Ad"], tp["Bd"], self.Tk, r0, tp["dcm_factors"])
        # Support bounds per axis at samples 1..N (the lower / upper foot of the support).
        # Stacked [lower, upper] (2, N, 2): the foot whose edge bounds each sample per axis.
        sup = tp["sup"]                                  # (N, 2) foothold indices
        e = est[sup.T]                                   # (2, N, 2): est of foot a, of foot b
        a, b = sup[:, :1], sup[:, 1:]
        # foot a where e_a <= e_b (lower) / e_a >= e_b (upper); with gradual underflow
        # e_a - e_b <= 0 exactly when e_a <= e_b
        f = np.where(self._pm_one * (e[0] - e[1]) <= 0.0, a, b)
        sl = slot_of[f]
        bound = np.where(sl >= 0, self._pm_half, footholds[f, self._ax2] + self._pm_half)
        (lo, hi), (lo_slot, hi_slot) = bound, sl
        terrain = {}
        if self._terrain:
            terrain = self._terrain_bounds(f, sl, footholds, T)
            lo, hi = terrain.pop("lo"), terrain.pop("hi")
        if self.clipped:
            hull = hull_rows_clipped(sup[:self.K], est, footholds, slot_of, self.plan, m,
                                     tp["groups"])
        else:
            hull = hull_rows(sup[:self.K], est, footholds, slot_of, self.plan.foot_half, m,
                             tp["groups"])
        reach_prev = np.zeros((m, 2))
        iu = T["iu"]
        if iu.size:
            reach_prev[iu] = np.where(T["prev_fixed"], footholds[T["prev"]], 0.0)
        return TickData(
            t=t, Tk=self.Tk, times=tp["times"], Ad=tp["Ad"], Bd=tp["Bd"],
            psi0=np.asarray(psi0, dtype=float),
            slot_step=T["slot_step"], slot_fixed=slot_fixed, slot_nominal=T["slot_nominal"],
            r0=r0, Rw=tp["Rw"], xr0=xr0, Xw=tp["Xw"], lo=lo, lo_slot=lo_slot, hi=hi,
            hi_slot=hi_slot, reach_prev_slot=T["reach_prev_slot"], reach_prev=reach_prev,
            reach_lo=T["reach_lo"], reach_hi=T["reach_hi"], touchdown_k=tp["touchdown_k"],
            com_distance=self.sl.com_distance, hd_max=self._hd_max, h_max=self._h_max,
            hard_terminal=self._hard,
            hull_n=hull[0], hull_w=hull[1], hull_lo=hull[2], hull_hi=hull[3], **terrain)

    def _terrain_bounds(self, f, sl, footholds, T) -> dict:
        """The support bounds on uneven terrain: ``f`` (2, N, 2) the foot bounding each
        sample [lower, upper] per axis, ``sl`` its slot (-1: fixed). A fixed foot bounds
        with its patch clipped to its surface; a slot foot with the patch relative to
        the slot (as on flat ground) and its surface as an absolute CoP bound."""
        h = self.plan.foot_half
        plo = np.maximum(footholds - h, self._surf_lo)
        phi = np.minimum(footholds + h, self._surf_hi)
        miss = plo > phi
        if miss.any():      # (a landing off its surface: the patch on its nearest edge)
            edge = np.clip(footholds, self._surf_lo, self._surf_hi)
            plo[miss], phi[miss] = edge[miss], edge[miss]
        ax = self._ax2
        fixed = sl < 0
        lo = np.where(fixed[0], plo[f[0], ax], -h)
        hi = np.where(fixed[1], phi[f[1], ax], h)
        cop_lo = np.where(fixed[0], -np.inf, self._surf_lo[f[0], ax])
        cop_hi = np.where(fixed[1], np.inf, self._surf_hi[f[1], ax])
        return dict(lo=lo, hi=hi, cop_lo=cop_lo, cop_hi=cop_hi,
                    region_lo=T["region_lo"], region_hi=T["region_hi"])


def _replace(d: TickData, **changes) -> TickData:
    """``dataclasses.replace`` of a TickData, without re-running ``__init__`` over every
    field (a tick calls it once; the field checks cost more than the fields)."""
    out = object.__new__(TickData)
    out.__dict__.update(d.__dict__)
    out.__dict__.update(changes)
    out.__post_init__()
    return out


def fold_fixed_slots(d: TickData) -> TickData:
    """The same problem with every footstep slot fixed and folded into the constants.

    When step adjustment is off (modes cop, cop+cmp) the slots p of eq. (11) are
    known numbers, so cop_ref = r0 + Rw p, xi_ref = xr0 + Xw p, the support bounds
    and the hull rows become constant and the QP needs no slot columns (they are
    dense: every sample's rows touch them, which is what makes the KKT system
    expensive to factorise). The step-deviation cost is then a constant, dropped."""
    used = d.slot_step >= 0
    if np.any(np.isnan(d.slot_fixed[used])):
        raise ValueError("fold_fixed_slots: a slot is free")
    P = np.where(used[:, None], d.slot_fixed, 0.0)
    lo, hi = d.lo.copy(), d.hi.copy()
    for bound, slot in ((lo, d.lo_slot), (hi, d.hi_slot)):
        has = slot >= 0
        bound += np.where(has, P[np.maximum(slot, 0), np.arange(2)[None, :]], 0.0)
    shift = np.einsum("kia,ia->k", d.hull_w, P)
    none = np.full_like(d.lo_slot, FREE)
    terrain = {}
    if d.cop_lo is not None:
        # the surfaces' absolute bounds become the support bounds where they are tighter
        lo, hi = np.maximum(lo, d.cop_lo), np.minimum(hi, d.cop_hi)
        terrain = dict(cop_lo=None, cop_hi=None, region_lo=None, region_hi=None)
    return _replace(
        d, slot_step=np.zeros(0, dtype=int), slot_fixed=np.zeros((0, 2)), slot_nominal=np.zeros((0, 2)),
        r0=d.r0 + d.Rw @ P, Rw=np.zeros((d.Rw.shape[0], 0)), xr0=d.xr0 + d.Xw @ P,
        Xw=np.zeros((d.Xw.shape[0], 0)), lo=lo, lo_slot=none, hi=hi, hi_slot=none.copy(),
        reach_prev_slot=np.zeros(0, dtype=int), reach_prev=np.zeros((0, 2)),
        reach_lo=np.zeros((0, 2)), reach_hi=np.zeros((0, 2)), touchdown_k=np.zeros(0, dtype=int),
        hull_w=np.zeros((d.hull_w.shape[0], 0, 2)), hull_lo=d.hull_lo + shift,
        hull_hi=d.hull_hi + shift, **terrain)


class SwingReach:
    """The swing-reach rule's bound on the first footstep slot (:mod:`drake_dcm.model.swing_reach`).

    While footstep j swings, the MPC keeps its own model of the swing foot: at rest on
    the foot's last foothold at lift-off, then along the path to the footstep it
    commanded at each tick (the path the swing trajectories follow). The slot of j is
    bounded by the reach of that state with the swing time left, on top of the reach
    limits relative to the stance foot; before lift-off (double support) by the reach of
    a whole swing from rest. The bound is on slot 0 only: that is the step whose foot
    stands on or left a landed foothold (a later step swings from a slot).

    Holds only functions of the plan; the swing state is the MPC's (:class:`MpcState`)."""

    def __init__(self, plan: FootstepPlan, limits):
        from drake_dcm.model.swing_reach import previous_same_side, rest_reach
        self.plan, self.limits = plan, limits
        self.prev_same = previous_same_side(plan)
        self.rest = rest_reach(plan.ssp, limits)

    def retimed(self, plan: FootstepPlan) -> "SwingReach":
        """The rule on ``plan``, the same footholds on another timeline."""
        out = copy.copy(self)
        out.plan = plan
        return out

    def state_at(self, swing, t: float, footholds: np.ndarray):
        """The swing foot's state at ``t`` (None outside single support): ``swing`` (the
        state of the last tick, or None) advanced to t along the path to the footstep
        commanded then (``footholds``, before this tick's solve)."""
        from drake_dcm.model.swing_reach import SwingState
        plan = self.plan
        ph = plan.phase(t)
        if len(ph.support) != 1 or ph.step < 0:
            return None
        j = ph.step
        if swing is None or swing.step != j:
            swing = SwingState.at_rest(j, plan.liftoff[j], footholds[self.prev_same[j]])
        if t > swing.t:
            swing = swing.advance(footholds[2 + j], plan.touchdown[j], t)
        return swing

    def box(self, swing, t: float, footholds: np.ndarray, step: int):
        """(lo, hi) (2,) of footstep ``step``'s reach: from ``swing`` with the swing time
        left while it swings, from rest over a whole swing before; None for a step
        whose foot does not stand on a landed foothold yet."""
        from drake_dcm.model.swing_reach import reach_interval
        if swing is not None and swing.step == step:
            return reach_interval(swing.x, swing.v, swing.a, self.plan.touchdown[step] - t,
                                  self.limits)
        if t < self.plan.liftoff[step] + 1e-9:
            x0 = footholds[self.prev_same[step]]
            return x0 - self.rest, x0 + self.rest
        return None

    def bound(self, d: TickData, swing, footholds: np.ndarray):
        """(d with slot 0's bound intersected with its reach box, the box actually
        applied (lo, hi) in world coordinates or None). Where the reach box and the
        reach limits relative to the stance foot do not meet (a stance foot pinned far
        from its plan), the reach box's point nearest to the limits is the bound: the
        foot cannot land elsewhere."""
        if d.m == 0 or d.slot_step[0] < 0 or not d.slot_free[:, 0].all() or \
                d.reach_prev_slot[0] >= 0:
            return d, None
        box = self.box(swing, d.t, footholds, int(d.slot_step[0]))
        if box is None:
            return d, None
        prev = d.reach_prev[0]
        l1, h1 = d.reach_lo[0] + prev, d.reach_hi[0] + prev
        l2, h2 = box
        lo, hi = np.maximum(l1, l2), np.minimum(h1, h2)
        apart = lo > hi
        if apart.any():
            point = np.where(h1 < l2, l2, h2)
            lo, hi = np.where(apart, point, lo), np.where(apart, point, hi)
        reach_lo, reach_hi = d.reach_lo.copy(), d.reach_hi.copy()
        reach_lo[0], reach_hi[0] = lo - prev, hi - prev
        return _replace(d, reach_lo=reach_lo, reach_hi=reach_hi), (lo, hi)

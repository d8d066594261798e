"""What the MPC's QP solver carries from one tick to the next, and the shifted warm start.

:class:`SolverState` is the solver's part of the MPC state (immutable, kept in the
controller's Context with the rest of :class:`drake_dcm.mpc.tick.MpcState`): the last
good solution as a warm start, the count of failed ticks in a row, OSQP's adapted step
size rho and the fixed scaling of the run. :class:`WarmStarter` moves a warm start to a
later tick: the samples are shifted in time along the horizon (each new sample the
linear interpolation of the old solution at its time), and when a footstep has landed
the slots are re-indexed (slot i now holds the step old slot i + 1 held).
"""
from __future__ import annotations

import dataclasses as dc

import numpy as np

from drake_dcm.mpc.problem import TickData
from drake_dcm.mpc.qp_layout import FixedRows, Layout
from drake_dcm.mpc.scaling import Scaling

SHIFT_MEMO = 8      # shift maps kept (one per distinct time step between solves; a run has 1-2)


def _frozen(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False
    return a


@dc.dataclass(frozen=True)
class WarmStart:
    """A good solution of the tick at ``t``: primal ``z``, dual ``y`` (OSQP's sign
    convention) and the footstep index of each slot."""
    t: float
    z: np.ndarray
    y: np.ndarray
    slot_step: np.ndarray

    def __post_init__(self):
        for a in (self.z, self.y, self.slot_step):
            _frozen(a)

    def __deepcopy__(self, memo):
        return self


@dc.dataclass(frozen=True)
class SolverState:
    """The QP solver's state after a tick (see the module docstring).

    ``scaling``: the fixed equilibration, computed from the first QP of the run;
    ``rho``: OSQP's step size as its adaptation left it (None: OSQP has not run yet);
    ``warm``: the last good solution (None: none yet, the next tick starts cold);
    ``streak``: ticks failed in a row (a failed tick's successor runs ADMM with a
    lower iteration cap, ``mpc.solver.streak_iter``)."""
    scaling: Scaling
    rho: float | None = None
    warm: WarmStart | None = None
    streak: int = 0

    def __deepcopy__(self, memo):
        return self


def _interpolate(v, a, b, f):
    va = v[a]
    return va + f * (v[b] - va)


class WarmStarter:
    """Moves a :class:`WarmStart` to the samples and slots of a later tick.

    The index maps of a time shift depend only on the shift (and the fixed sample
    grid): they are a cache, memoised per shift."""

    def __init__(self, lay: Layout, rows: FixedRows, Tk: np.ndarray):
        self.lay, self.rows = lay, rows
        self._offsets = np.concatenate([[0.0], np.cumsum(Tk)])
        self._shift_cache = {}

    def shift_maps(self, dt):
        """Index maps (primal, dual) that move a solution dt later on the sample grid:
        each new sample k is the linear interpolation of the old solution at
        t_k + dt (the last sample is held); slots and non-sample rows are kept.
        A map (a, b, f) gives new = old[a] + f (old[b] - old[a])."""
        key = round(dt * 1e12)          # (round without digits: an int, much faster)
        w = self._shift_cache.get(key)
        if w is None:
            lay, R, N = self.lay, self.rows, self.lay.N
            off = self._offsets
            tq = off[1:] + dt                                 # new samples 1..N, old time axis
            s = np.clip(np.searchsorted(off[1:], tq, side="right") - 1, 0, N - 1)
            s1 = np.minimum(s + 1, N - 1)
            span = np.where(s1 > s, off[1:][s1] - off[1:][s], 1.0)
            frac = np.where(s1 > s, np.clip((tq - off[1:][s]) / span, 0.0, 1.0), 0.0)

            def shift_map(n, blocks):
                """blocks: index arrays (N or K samples, c components) of the entries
                that move with the samples; every other entry is kept as it is."""
                a, b, f = np.arange(n), np.arange(n), np.zeros(n)
                for rw in blocks:
                    K = rw.shape[0]
                    a[rw] = rw[np.minimum(s[:K], K - 1)]
                    b[rw] = rw[np.minimum(s1[:K], K - 1)]
                    f[rw] = frac[:K, None]
                return a, b, f
            k1 = np.arange(1, N + 1)
            xb = [lay.S(ax, k1[:, None], lay.comps[None, :]) for ax in range(2)]
            S = R.stack
            yb = [S["dyn"][ax].reshape(N, len(lay.dyn)) for ax in range(2)]
            yb += [S[name][ax][:, None] for name in ("lo", "hi", "hd", "h", "reach15", "cop_abs")
                   for ax in range(2) if S[name].size]
            yb.append(R.blocks["hull"][:, None])
            w = (shift_map(lay.n, xb), shift_map(R.n_rows, yb))
            if len(self._shift_cache) < SHIFT_MEMO:
                self._shift_cache[key] = w
        return w

    def warm(self, prev: WarmStart, d: TickData):
        """(x, y): ``prev`` moved to the samples and slots of the tick ``d`` (new arrays;
        ``prev`` is not written)."""
        x, y, slot_prev = prev.z, prev.y, prev.slot_step
        lay, R, N, m = self.lay, self.rows, self.lay.N, self.lay.m
        if d.t > prev.t:
            mx, my = self.shift_maps(d.t - prev.t)
            x, y = _interpolate(x, *mx), _interpolate(y, *my)
        else:
            x, y = x.copy(), y.copy()
        xx = x.reshape(2, lay.per_axis)
        if slot_prev is not d.slot_step and not np.array_equal(slot_prev, d.slot_step):
            # A footstep landed: slot i now holds the step old slot i+1 held.
            src = np.full(m, -1)
            for i, j in enumerate(d.slot_step):
                hit = np.nonzero((slot_prev == j) & (j >= 0))[0]
                if hit.size:
                    src[i] = hit[0]
            has = src >= 0
            srcc = np.maximum(src, 0)
            p = xx[:, lay.nx * N:]
            fill = np.where(d.slot_free, d.slot_nominal.T, d.slot_value)
            p[:] = np.where(has[None, :], p[:, srcc], fill)
            for name in ("slot", "region"):
                rw = R.stack[name]
                if rw.size:
                    y[rw] = np.where(has[None, :], y[rw[:, srcc]], 0.0)
        return x, y

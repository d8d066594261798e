"""The terrain a walk is planned over: a flat floor and axis-aligned boxes standing on it
(stair treads, stepping stones), each a horizontal top surface.

A foothold stands on a :class:`Surface`: the top of the highest box under the foot centre,
or the floor. Everything the plan, the MPC, the swing foot and the simulation need about
the terrain is asked here: the height under a point (:meth:`Terrain.height_at`), the
highest terrain under a foot-sized rectangle (:meth:`Terrain.footprint_max`, what a swing
foot must clear) and the part of a foot that rests on its surface (:func:`clip_patch`).
"""
from __future__ import annotations

import dataclasses as dc
import math

import numpy as np

# A point on a box's edge belongs to the box; heights equal to this are one surface.
_EPS = 1e-9


@dc.dataclass(frozen=True)
class Surface:
    """A horizontal rectangle [lo, hi] (x, y) at height z; the floor is unbounded
    (lo = -inf, hi = inf). ``box``: the index of its terrain box, -1 for the floor."""
    lo: tuple[float, float]
    hi: tuple[float, float]
    z: float
    box: int = -1

    @property
    def bounded(self) -> bool:
        return self.box >= 0


@dc.dataclass(frozen=True)
class Box:
    """A terrain box: its top rectangle [lo, hi] (x, y) at height ``top``, standing on the
    floor."""
    lo: tuple[float, float]
    hi: tuple[float, float]
    top: float

    @classmethod
    def from_centre(cls, centre, size, top) -> "Box":
        cx, cy = float(centre[0]), float(centre[1])
        hx, hy = 0.5 * float(size[0]), 0.5 * float(size[1])
        return cls((cx - hx, cy - hy), (cx + hx, cy + hy), float(top))


class Terrain:
    """A floor at height ``floor`` and the boxes on it (see the module docstring)."""

    def __init__(self, floor: float = 0.0, boxes=()):
        self.floor = float(floor)
        self.boxes = tuple(boxes)
        b = self.boxes
        self._lo = np.array([x.lo for x in b], dtype=float).reshape(-1, 2)
        self._hi = np.array([x.hi for x in b], dtype=float).reshape(-1, 2)
        self._top = np.array([x.top for x in b], dtype=float)

    @classmethod
    def from_scenario(cls, s) -> "Terrain":
        return cls(s.height.ground, [Box.from_centre(b.center, b.size, b.top)
                                     for b in s.terrain.boxes])

    @property
    def flat(self) -> bool:
        return not self.boxes

    def surface_at(self, x: float, y: float) -> Surface:
        """The surface a foot centred at (x, y) stands on: the highest box top that
        contains the point (its edges included), or the floor."""
        best = -1
        for i, bx in enumerate(self.boxes):
            if (bx.lo[0] - _EPS <= x <= bx.hi[0] + _EPS and bx.lo[1] - _EPS <= y <= bx.hi[1] + _EPS
                    and (best < 0 or bx.top > self.boxes[best].top)):
                best = i
        if best < 0 or self.boxes[best].top <= self.floor:
            return Surface((-math.inf, -math.inf), (math.inf, math.inf), self.floor)
        bx = self.boxes[best]
        return Surface(bx.lo, bx.hi, bx.top, best)

    def height_at(self, x: float, y: float) -> float:
        return self.surface_at(x, y).z

    def footprint_max(self, centres, half) -> np.ndarray:
        """(n,): the highest terrain under each axis-aligned rectangle ``centre +- half``
        (``centres`` (n, 2)): the floor, or the top of a box the rectangle overlaps with
        a positive area."""
        c = np.atleast_2d(np.asarray(centres, dtype=float))
        out = np.full(len(c), self.floor)
        if not self.boxes:
            return out
        h = np.asarray(half, dtype=float)
        lo, hi = c - h, c + h                                     # (n, 2)
        over = np.all((lo[:, None, :] < self._hi[None] - _EPS)
                      & (hi[:, None, :] > self._lo[None] + _EPS), axis=2)   # (n, boxes)
        tops = np.where(over, self._top[None], -np.inf)
        return np.maximum(out, tops.max(axis=1))

    def overlapping(self, lo, hi) -> list[int]:
        """Indices of the boxes whose top overlaps the rectangle [lo, hi] with a positive
        area."""
        return [i for i, bx in enumerate(self.boxes)
                if lo[0] < bx.hi[0] - _EPS and hi[0] > bx.lo[0] + _EPS
                and lo[1] < bx.hi[1] - _EPS and hi[1] > bx.lo[1] + _EPS]

    def profile(self, x0: float, x1: float, y: float, n: int = 400):
        """(x (n), z (n)): the terrain's height along y = const, for side views."""
        x = np.linspace(x0, x1, n)
        return x, np.array([self.height_at(float(v), y) for v in x])


def clip_patch(centre, half, surface: Surface | None, margin: float = 0.0):
    """(lo, hi): the foot's contact patch ``centre +- half`` clipped to its surface shrunk
    by ``margin`` (the part of the foot that rests on it, away from the edge a foot rolls
    about); the whole patch on the floor. A patch that misses it collapses onto its
    nearest edge (lo = hi there)."""
    c = np.asarray(centre, dtype=float)[:2]
    h = np.asarray(half, dtype=float)
    lo, hi = c - h, c + h
    if surface is None or not surface.bounded:
        return lo, hi
    slo, shi = support_rectangle(surface, margin)
    lo2, hi2 = np.maximum(lo, slo), np.minimum(hi, shi)
    bad = lo2 > hi2
    lo2[bad] = hi2[bad] = np.clip(c[bad], slo[bad], shi[bad])
    return lo2, hi2


def support_rectangle(surface: Surface, margin: float):
    """(lo, hi) of a bounded surface shrunk by ``margin`` at each edge (never past its
    centre line)."""
    lo, hi = np.asarray(surface.lo, float), np.asarray(surface.hi, float)
    mid = 0.5 * (lo + hi)
    return np.minimum(lo + margin, mid), np.maximum(hi - margin, mid)


def derived_region(surface: Surface, half, margin: float):
    """The region a foot centre may be moved within on a bounded surface (a stone, a
    tread), per axis: where the surface is at least the contact patch plus a margin at
    each side long, the whole patch stays ``margin`` inside its edges; where it is
    shorter (a stone smaller than the foot), the centre stays ``margin`` inside them.
    (lo, hi), each (2,)."""
    lo, hi = np.asarray(surface.lo, float), np.asarray(surface.hi, float)
    h = np.asarray(half, dtype=float)
    fits = hi - lo >= 2.0 * h + 2.0 * margin - _EPS
    shrink = np.where(fits, h + margin, margin)
    rlo, rhi = lo + shrink, hi - shrink
    mid = 0.5 * (lo + hi)
    rlo, rhi = np.minimum(rlo, mid), np.maximum(rhi, mid)
    return rlo, rhi

"""Footstep plan, phase timing, support polygons and the CoP reference.

Timing follows the paper (Sec. IV): an initial double support (DSP), then for
each step a single support (SSP) followed by a middle DSP, the last one being
the final DSP. Footholds are numbered: 0 = initial left foot, 1 = initial right
foot, 2 + j = footstep j. Everything the MPC needs about the plan is expressed
in foothold indices so that a foothold can be a decision variable (eq. 11):
the CoP reference at time t is a weighted sum of foothold positions and the
support polygon is one foothold (SSP) or the hull of two (DSP).

Footholds are 3-D: each has a height (the top of the terrain it stands on,
:mod:`drake_dcm.model.terrain`), and may have a surface smaller than the foot (a
stepping stone), in which case its support is the part of the contact patch on the
surface, and a region (a rectangle) within which the MPC may move it. A plan without
terrain has every foothold on the floor, no regions, and the whole patch as support.
"""
from __future__ import annotations

import bisect
import copy
import dataclasses as dc
import math

import numpy as np

from drake_dcm.config.scenario import Scenario
from drake_dcm.model.terrain import Terrain, clip_patch, derived_region


# Timelines FootstepPlan.on_timeline keeps (a run walks one per adaptation).
TIMELINE_MEMO = 64


@dc.dataclass(frozen=True)
class Phase:
    t0: float
    t1: float
    support: tuple[int, ...]       # foothold indices on the ground
    ref_from: tuple[tuple[int, float], ...]   # CoP reference at t0 as (foothold, weight)
    ref_to: tuple[tuple[int, float], ...]     # CoP reference at t1
    step: int                      # footstep index in swing (SSP) or just placed (DSP), -1 initial


class FootstepPlan:
    """The footholds, their sides and the phase timeline of one walk."""

    def __init__(self, left, right, steps, initial_dsp, ssp, middle_dsp, final_dsp,
                 foot_half, heights=None, surfaces=None, regions=None, terrain=None,
                 sole_half=None, support_margin: float = 0.0):
        """``heights`` (2 + n): each foothold's z (default: all 0); ``surfaces``: each
        foothold's :class:`~drake_dcm.model.terrain.Surface` (None: the floor, the whole
        patch supports); ``regions``: each foothold's (lo, hi) region of its centre, or
        None; ``terrain``: what the footholds stand on (the swing foot clears it);
        ``sole_half``: the whole sole's half-size (default ``foot_half``);
        ``support_margin``: a foot's support on a bounded surface stays this far inside
        its edges."""
        self.sides = ["left", "right"] + [s for s, _ in steps]
        self.nominal = np.array([left, right] + [p[:2] for _, p in steps], dtype=float)
        self.foot_half = np.asarray(foot_half, dtype=float)
        self.sole_half = self.foot_half if sole_half is None else np.asarray(sole_half, float)
        nf = len(self.sides)
        self.heights = np.zeros(nf) if heights is None else np.asarray(heights, dtype=float)
        self.surfaces = tuple(surfaces) if surfaces is not None else (None,) * nf
        self.regions = np.empty((nf, 2, 2))
        self.regions[:, 0], self.regions[:, 1] = -np.inf, np.inf
        for i, r in enumerate(regions if regions is not None else ()):
            if r is not None:
                self.regions[i] = np.asarray(r, dtype=float).reshape(2, 2)
        self.terrain = terrain if terrain is not None else Terrain()
        self.support_margin = float(support_margin)
        # whether any foothold's support is less than its patch (the polygons clip it)
        self.clipped = any(sf is not None and sf.bounded for sf in self.surfaces)
        self.has_regions = bool(np.isfinite(self.regions).any())
        # whether a foothold, as planned, has less support than its whole patch (a stone)
        self.partial = self.clipped and any(
            np.any(hi - lo < 2.0 * self.foot_half - 1e-9)
            for lo, hi in (self.patch(i, self.nominal[i]) for i in range(nf)))
        self.uneven = bool(np.ptp(self.heights) > 0.0)
        self.ssp, self.middle_dsp = ssp, middle_dsp
        self.initial_dsp, self.final_dsp = initial_dsp, final_dsp
        self.n_steps = len(steps)
        liftoff, touchdown, t = [], [], initial_dsp
        for _ in range(self.n_steps):       # (summed in order: the times as walked)
            liftoff.append(t)
            t += ssp
            touchdown.append(t)
            t += middle_dsp
        self._timeline(liftoff, touchdown)

    def _timeline(self, liftoff, touchdown) -> None:
        """The phases of footstep j swinging over [liftoff[j], touchdown[j]]: the initial
        DSP until liftoff[0], each step's SSP then the DSP until the next liftoff, the
        final DSP for ``final_dsp`` after the last touchdown."""
        latest = {"left": 0, "right": 1}
        phases: list[Phase] = []
        n = self.n_steps
        self.liftoff = np.array(liftoff, dtype=float).reshape(n)
        self.touchdown = np.array(touchdown, dtype=float).reshape(n)
        self._timing = np.concatenate([self.liftoff, self.touchdown])
        self._timing.flags.writeable = False
        self._timelines = {}        # on_timeline's memo
        if n == 0:
            mid = ((0, 0.5), (1, 0.5))
            phases.append(Phase(0.0, self.initial_dsp + self.final_dsp, (0, 1), mid, mid, -1))
        else:
            stance0 = latest[_other(self.sides[2])]
            phases.append(Phase(0.0, float(self.liftoff[0]), (0, 1), ((0, 0.5), (1, 0.5)),
                                ((stance0, 1.0),), -1))
        for j in range(n):
            side = self.sides[2 + j]
            stance = latest[_other(side)]
            t0, t1 = float(self.liftoff[j]), float(self.touchdown[j])
            phases.append(Phase(t0, t1, (stance,), ((stance, 1.0),), ((stance, 1.0),), j))
            new = 2 + j
            latest[side] = new
            last = j == n - 1
            t2 = t1 + self.final_dsp if last else float(self.liftoff[j + 1])
            target = ((stance, 0.5), (new, 0.5)) if last else ((new, 1.0),)
            phases.append(Phase(t1, t2, (stance, new), ((stance, 1.0),), target, j))
        self.phases = phases
        self.duration = phases[-1].t1
        self._t0 = [p.t0 for p in phases]

    def with_timing(self, liftoff, touchdown) -> "FootstepPlan":
        """The same footholds on another timeline (step timing adaptation): footstep j
        swings over [liftoff[j], touchdown[j]]; the final DSP keeps its duration."""
        out = copy.copy(self)
        out._timeline(liftoff, touchdown)
        out._timelines = {}
        return out

    def on_timeline(self, tau) -> "FootstepPlan":
        """:meth:`with_timing` of the timeline ``tau`` = [liftoff (n), touchdown (n)]
        (a sequence), memoised: the systems that walk an adapted timeline ask for its plan
        at every step. The memo is a cache of functions of this plan (TIMELINE_MEMO
        timelines, the oldest dropped)."""
        key = tuple(tau)
        hit = self._timelines.get(key)
        if hit is None:
            n = self.n_steps
            hit = self.with_timing(key[:n], key[n:])
            if len(self._timelines) >= TIMELINE_MEMO:
                del self._timelines[next(iter(self._timelines))]
            self._timelines[key] = hit
        return hit

    @property
    def timing(self) -> np.ndarray:
        """The timeline as one read-only vector [liftoff (n), touchdown (n)]."""
        return self._timing

    @classmethod
    def from_scenario(cls, s: Scenario) -> "FootstepPlan":
        g = s.gait
        half = contact_half(s)
        geo = foothold_geometry(s)
        kw = {}
        if not geo["terrain"].flat or np.any(geo["heights"]) or geo["has_regions"]:
            kw = dict(heights=geo["heights"], surfaces=geo["surfaces"], regions=geo["regions"],
                      terrain=geo["terrain"], support_margin=s.terrain.support_margin)
        return cls(g.left_foot, g.right_foot, [(f.side, f.position) for f in g.footsteps],
                   g.initial_dsp, g.ssp, g.middle_dsp, g.final_dsp, half,
                   sole_half=(0.5 * s.robot.foot_length, 0.5 * s.robot.foot_width), **kw)

    # ------------------------------------------------------------ queries
    def phase_index(self, t: float) -> int:
        """The last phase with t0 <= t + 1e-9 (bisect on a list: per-step callers)."""
        return max(0, bisect.bisect_right(self._t0, t + 1e-9) - 1)

    def phase(self, t: float) -> Phase:
        """The phase at time t; after the plan ends the last DSP goes on (standing)."""
        return self.phases[self.phase_index(t)]

    def is_final_stand(self, t: float) -> bool:
        return t >= self.duration or self.phase_index(t) == len(self.phases) - 1

    def cop_reference_weights(self, t: float) -> dict[int, float]:
        """CoP reference at t as {foothold: weight}: the foot centre in SSP, moving
        linearly from one foot to the next across a DSP."""
        p = self.phase(t)
        s = 1.0 if p.t1 <= p.t0 else float(np.clip((t - p.t0) / (p.t1 - p.t0), 0.0, 1.0))
        w: dict[int, float] = {}
        for idx, wt in p.ref_from:
            w[idx] = w.get(idx, 0.0) + (1.0 - s) * wt
        for idx, wt in p.ref_to:
            w[idx] = w.get(idx, 0.0) + s * wt
        return w

    def cop_reference(self, t: float, footholds=None) -> np.ndarray:
        pos = self.nominal if footholds is None else footholds
        return sum(wt * pos[i] for i, wt in self.cop_reference_weights(t).items())

    def support(self, t: float) -> tuple[int, ...]:
        return self.phase(t).support

    def patch(self, i: int, centre) -> tuple[np.ndarray, np.ndarray]:
        """(lo, hi) of foothold ``i``'s support with its centre at ``centre``: the contact
        patch, clipped to the foothold's surface (``support_margin`` inside its edges)."""
        return clip_patch(centre, self.foot_half, self.surfaces[i], self.support_margin)

    def support_polygon(self, t: float, footholds=None) -> np.ndarray:
        """Vertices (counter-clockwise) of the support polygon at t: one axis-aligned
        foot rectangle in SSP, the convex hull of both in DSP (each foot's patch clipped
        to its surface)."""
        pos = self.nominal if footholds is None else footholds
        if not self.clipped:
            corners = np.concatenate([foot_corners(pos[i], self.foot_half)
                                      for i in self.support(t)])
        else:
            corners = np.concatenate([box_corners(*self.patch(i, pos[i]))
                                      for i in self.support(t)])
        return convex_hull(corners)

    def support_box(self, t: float, footholds=None) -> tuple[np.ndarray, np.ndarray]:
        """Per-axis bounds [lo, hi] of the support polygon (what the per-axis MPC uses)."""
        pos = self.nominal if footholds is None else footholds
        if self.clipped:
            pr = [self.patch(i, pos[i]) for i in self.support(t)]
            return (np.min([lo for lo, _ in pr], axis=0), np.max([hi for _, hi in pr], axis=0))
        sup = np.array([pos[i] for i in self.support(t)])
        return sup.min(axis=0) - self.foot_half, sup.max(axis=0) + self.foot_half

    def support_height(self, t: float) -> float:
        """The height of the CoP reference at t: its footholds' heights, weighted as the
        reference weighs their positions."""
        return float(sum(wt * self.heights[i] for i, wt in self.cop_reference_weights(t).items()))

    def support_height_knots(self) -> tuple[np.ndarray, np.ndarray]:
        """(times, heights): :meth:`support_height` is linear in time within each phase,
        so these knots (each phase's start and end) give it exactly by interpolation."""
        ts, zs = [], []
        for p in self.phases:
            for tt, ref in ((p.t0, p.ref_from), (p.t1, p.ref_to)):
                ts.append(tt)
                zs.append(sum(wt * self.heights[i] for i, wt in ref))
        return np.array(ts), np.array(zs)

    def feet_on_ground(self, t: float) -> tuple[int | None, int | None]:
        """(left foothold, right foothold) on the ground at t, None while in the air."""
        p = self.phase(t)
        out = [None, None]
        for i in p.support:
            out[0 if self.sides[i] == "left" else 1] = i
        return out[0], out[1]

    def stance_foothold_before(self, step: int) -> int:
        """The foothold the robot stands on while footstep ``step`` swings."""
        return self.phases[1 + 2 * step].support[0]


def walked_timeline(walked, commanded, t: float) -> np.ndarray:
    """The timeline ``walked`` (2 n: [liftoff, touchdown]) with the ``commanded`` one
    taken at t: an entry not yet passed (> t) becomes max(commanded, t) (an event asked
    for in the past happens now); passed entries and non-finite commands are kept."""
    out = np.array(walked, dtype=float)
    for i, v in enumerate(commanded):
        v = float(v)
        if out[i] > t + 1e-9 and math.isfinite(v):
            out[i] = max(v, t)
    return out


def _other(side: str) -> str:
    return "right" if side == "left" else "left"


def contact_half(s: Scenario) -> tuple[float, float]:
    """Half-size of the contact patch under each foot: the sole, or less of it on a rock
    (``gait.contact_size``)."""
    sole = (s.robot.foot_length, s.robot.foot_width)
    return tuple(0.5 * (min(c, f) if c > 0 else f) for c, f in zip(s.gait.contact_size, sole))


def foothold_geometry(s: Scenario) -> dict:
    """Each foothold's height, surface and region from the scenario's terrain:
    ``heights`` (2 + n), ``surfaces`` (Surface per foothold), ``regions`` ((lo, hi) or
    None per foothold), ``given_z`` (per footstep: the z the scenario gives, or None),
    ``derived`` (per footstep: whether its region comes from its box), ``terrain``,
    ``has_regions``. The initial feet stand on the terrain under them and have no
    region; a footstep's region is its own (``region``) or, with ``terrain.regions``, its
    box's (:func:`~drake_dcm.model.terrain.derived_region`)."""
    terrain = Terrain.from_scenario(s)
    g = s.gait
    half = contact_half(s)
    heights, surfaces, regions, given, derived = [], [], [], [], []
    for p in (g.left_foot, g.right_foot):
        sf = terrain.surface_at(float(p[0]), float(p[1]))
        heights.append(sf.z)
        surfaces.append(sf)
        regions.append(None)
    for f in g.footsteps:
        x, y = float(f.position[0]), float(f.position[1])
        sf = terrain.surface_at(x, y)
        surfaces.append(sf)
        given.append(float(f.position[2]) if len(f.position) > 2 else None)
        heights.append(sf.z)
        if len(f.region) == 4:
            r = f.region
            regions.append(((r[0], r[2]), (r[1], r[3])))
            derived.append(False)
        elif s.terrain.regions and sf.bounded:
            regions.append(derived_region(sf, half, s.terrain.region_margin))
            derived.append(True)
        else:
            regions.append(None)
            derived.append(False)
    return dict(heights=np.array(heights), surfaces=surfaces, regions=regions, given_z=given,
                derived=derived, terrain=terrain,
                has_regions=any(r is not None for r in regions))


def box_corners(lo, hi) -> np.ndarray:
    """The 4 corners of the axis-aligned rectangle [lo, hi]."""
    return np.array([[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]]])


def foot_corners(centre, half) -> np.ndarray:
    cx, cy = centre[0], centre[1]
    hx, hy = half
    return np.array([[cx - hx, cy - hy], [cx + hx, cy - hy], [cx + hx, cy + hy], [cx - hx, cy + hy]])


def convex_hull(points: np.ndarray) -> np.ndarray:
    """Andrew's monotone chain; counter-clockwise vertices without repetition."""
    pts = sorted(set(map(tuple, np.round(points, 12))))
    if len(pts) <= 2:
        return np.array(pts)

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower, upper = [], []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return np.array(lower[:-1] + upper[:-1])


def distance_outside(polygon: np.ndarray, p) -> float:
    """Distance from p to a convex CCW polygon (0 inside)."""
    px, py = float(p[0]), float(p[1])
    qx, qy = closest_point(polygon_edges(polygon), px, py)
    return math.hypot(px - qx, py - qy)


def depth_inside(polygon: np.ndarray, p) -> float:
    """Signed distance from p to the nearest edge line of a convex CCW polygon:
    positive inside (how far p could move before leaving), <= 0 outside."""
    px, py = float(p[0]), float(p[1])
    return min((ex * (py - ay) - ey * (px - ax)) / math.sqrt(ee)
               for ax, ay, ex, ey, ee in polygon_edges(polygon))


def project_to_polygon(polygon: np.ndarray, p) -> np.ndarray:
    """Closest point of a convex CCW polygon to p (p itself when inside)."""
    return np.array(closest_point(polygon_edges(polygon), float(p[0]), float(p[1])))


def polygon_edges(polygon: np.ndarray) -> list[tuple[float, ...]]:
    """The edges of a CCW polygon as (ax, ay, ex, ey, |e|^2) in plain floats, for
    :func:`closest_point`: e goes from vertex a to the next one."""
    pts = polygon.tolist()
    n = len(pts)
    out = []
    for i in range(n):
        ax, ay = pts[i]
        bx, by = pts[(i + 1) % n]
        ex, ey = bx - ax, by - ay
        out.append((ax, ay, ex, ey, max(ex * ex + ey * ey, 1e-18)))
    return out


def closest_point(edges, px: float, py: float) -> tuple[float, float]:
    """Closest point to (px, py) of a convex CCW polygon given by its
    :func:`polygon_edges`; (px, py) itself when inside (left of every edge).

    Plain float arithmetic: the polygons have 4-8 vertices and the plant calls this
    twice per millisecond step, where per-vertex numpy calls cost ten times more."""
    for ax, ay, ex, ey, _ in edges:
        if ex * (py - ay) - ey * (px - ax) < 0:
            break
    else:
        return px, py
    best, best_d = (px, py), math.inf
    for ax, ay, ex, ey, ee in edges:
        s = min(1.0, max(0.0, ((px - ax) * ex + (py - ay) * ey) / ee))
        qx, qy = ax + s * ex, ay + s * ey
        d = (px - qx) ** 2 + (py - qy) ** 2
        if d < best_d:
            best, best_d = (qx, qy), d
    return best

"""Uneven terrain: the 3-D footstep plan (heights, surfaces, regions, the support on a
surface smaller than the foot), the CoM height plan over stairs, the MPC's terrain
bounds, and the reduced model walking the three terrain scenarios with every foot on
its surface and, with step adjustment, in its region."""
import math

import numpy as np
import pytest

from drake_dcm.config.load import load_scenario
from drake_dcm.evaluation.log import make_log
from drake_dcm.model.gait import FootstepPlan
from drake_dcm.model.height import HeightPlan
from drake_dcm.model.terrain import Box, Terrain, clip_patch, derived_region
from drake_dcm.mpc.problem import ProblemBuilder
from drake_dcm.simulation.lipm import run_lipm


def _plan(name):
    s = load_scenario(name)
    return s, FootstepPlan.from_scenario(s)


def test_surface_is_the_highest_box_under_the_point():
    t = Terrain(0.0, [Box((0.0, -0.5), (1.0, 0.5), 0.15), Box((0.5, -0.5), (1.0, 0.5), 0.30)])
    assert t.height_at(-0.1, 0.0) == 0.0
    assert t.height_at(0.2, 0.0) == 0.15
    assert t.height_at(0.7, 0.0) == 0.30
    sf = t.surface_at(0.7, 0.0)
    assert sf.bounded and sf.box == 1 and sf.lo == (0.5, -0.5)
    assert not t.surface_at(2.0, 0.0).bounded
    # a foot across the step edge: the upper tread is under it
    assert t.footprint_max([[0.45, 0.0]], [0.11, 0.065])[0] == 0.30
    assert t.footprint_max([[0.45, 0.0]], [0.04, 0.065])[0] == 0.15


def test_stairs_footholds_stand_on_their_treads():
    s, plan = _plan("stairs_up")
    assert plan.heights.tolist() == pytest.approx([0, 0, .15, .15, .30, .30, .45, .45, .60, .60])
    assert plan.uneven and plan.has_regions
    for k in range(2, 2 + plan.n_steps):
        lo, hi = plan.regions[k]
        sf = plan.surfaces[k]
        assert sf.bounded and np.all(lo <= plan.nominal[k]) and np.all(plan.nominal[k] <= hi)
        # a tread longer than the patch: the whole patch stays region_margin inside it
        half = plan.foot_half
        assert lo[0] == pytest.approx(sf.lo[0] + half[0] + s.terrain.region_margin)
        assert hi[0] == pytest.approx(sf.hi[0] - half[0] - s.terrain.region_margin)


def test_stone_smaller_than_the_foot_supports_only_its_top():
    s, plan = _plan("stepping_stones")
    k = 2                                            # stone 1: 0.15 x 0.12 m at z 0.13
    sf = plan.surfaces[k]
    assert plan.heights[k] == pytest.approx(0.13) and plan.partial
    m = s.terrain.support_margin
    lo, hi = plan.patch(k, plan.nominal[k])
    assert lo == pytest.approx(np.array(sf.lo) + m) and hi == pytest.approx(np.array(sf.hi) - m)
    # its region keeps the centre region_margin inside the stone
    rlo, rhi = plan.regions[k]
    assert rlo == pytest.approx(np.array(sf.lo) + s.terrain.region_margin)
    # a foot 3 cm off the stone's centre still rests on the whole stone (shrunk)
    lo2, hi2 = plan.patch(k, plan.nominal[k] + [0.03, 0.0])
    assert lo2 == pytest.approx(lo) and hi2 == pytest.approx(hi)
    # the SSP support polygon on the stone (footstep 1 swinging) is that rectangle
    t = 0.5 * (plan.liftoff[1] + plan.touchdown[1])
    assert plan.support(t) == (k,)
    poly = plan.support_polygon(t)
    assert poly.min(axis=0) == pytest.approx(lo) and poly.max(axis=0) == pytest.approx(hi)


def test_clip_patch_that_misses_its_surface_collapses_on_the_edge():
    t = Terrain(0.0, [Box((0.0, 0.0), (0.1, 0.1), 0.1)])
    sf = t.surface_at(0.05, 0.05)
    lo, hi = clip_patch([0.5, 0.05], [0.05, 0.05], sf)
    assert lo[0] == hi[0] == 0.1 and lo[1] == 0.0 and hi[1] == 0.1
    rlo, rhi = derived_region(sf, [0.11, 0.065], 0.02)
    assert rlo.tolist() == pytest.approx([0.02, 0.02]) and rhi.tolist() == pytest.approx([0.08, 0.08])


@pytest.mark.parametrize("name,rise", [("stairs_up", 0.60), ("stairs_down", -0.60)])
def test_com_height_follows_the_stairs(name, rise):
    s, plan = _plan(name)
    h = HeightPlan.from_scenario(s, plan)
    z0 = s.height.com_height + plan.heights[0]
    assert float(h.z(0.0)) == pytest.approx(z0)
    t_end = plan.duration + s.sim.settle_time
    assert float(h.z(t_end)) == pytest.approx(z0 + rise, abs=1e-9)
    t = np.linspace(0.0, t_end, 2001)
    z = h.z(t)
    dz = np.diff(z)
    assert np.all(dz * math.copysign(1.0, rise) >= -1e-12), "the CoM height is not monotone"
    # the CoM stays between com_height above the lower and the upper foot in support
    for tt, zz in zip(t[::20], z[::20]):
        sup = plan.support(float(tt))
        zs = [plan.heights[i] for i in sup]
        assert min(zs) + s.height.com_height - 0.16 <= zz <= max(zs) + s.height.com_height + 1e-9
    # omega solves the Riccati equation about the support's varying height
    tm = np.linspace(0.5, plan.duration, 300)
    w = h.omega(tm)
    assert np.allclose(w ** 2 - h.omega_dot(tm), h.stiffness(tm))
    dt = 1e-4
    wd = (h.omega(tm + dt) - h.omega(tm - dt)) / (2 * dt)
    rhs = w ** 2 - (h.g + h.zdd(tm)) / (h.z(tm) - h.ground_at(tm))
    assert np.max(np.abs(wd - rhs)) < 5e-2


def test_flat_plan_has_no_terrain():
    s, plan = _plan("paper_comparison")
    assert not (plan.clipped or plan.has_regions or plan.uneven)
    assert HeightPlan.from_scenario(s, plan).constant or s.height.change
    b = ProblemBuilder(s, plan, HeightPlan.from_scenario(s, plan))
    assert not b.terrain_rows


def test_tick_bounds_on_stones():
    """A slot on a stone: the CoP bounds stay on the stone, the slot in its region."""
    s, plan = _plan("stepping_stones")
    b = ProblemBuilder(s, plan, HeightPlan.from_scenario(s, plan))
    assert b.terrain_rows
    t = float(plan.liftoff[0]) + 0.1            # footstep 0 swings onto stone 1
    psi0 = np.zeros((2, 5))
    psi0[:, 0] = psi0[:, 1] = psi0[:, 2] = plan.cop_reference(t)
    d = b.build(t, psi0, plan.nominal.copy())
    j = list(d.slot_step).index(0)
    assert d.region_lo[j] == pytest.approx(plan.regions[2, 0])
    assert d.region_hi[j] == pytest.approx(plan.regions[2, 1])
    m = s.terrain.support_margin
    stones = [(np.array(sf.lo) + m, np.array(sf.hi) - m) for sf in plan.surfaces[2:]]
    # the samples bounded by a slot (a footstep still to land): the CoP on its stone
    on = np.isfinite(d.cop_lo[:, 0])
    assert on.sum() > 10
    # (per axis: in double support the lower edge is one foot's, the upper the other's)
    for lo, hi in zip(d.cop_lo[on], d.cop_hi[on]):
        for ax in range(2):
            assert any(np.isclose(lo[ax], a[ax]) for a, _ in stones), (lo, hi)
            assert any(np.isclose(hi[ax], b[ax]) for _, b in stones), (lo, hi)
    # and the first of them is footstep 0's stone
    assert np.allclose(d.cop_lo[on][0], stones[0][0])


def _feet_on_surfaces(run, plan):
    """Worst (height error, distance outside the surface, distance outside the region)
    of the plant's feet on the ground over the run."""
    log = make_log(run)
    terrain = plan.terrain
    zerr, out_s, out_r = 0.0, -np.inf, -np.inf
    for key, side in (("left_foot", "left"), ("right_foot", "right")):
        feet = log[key]
        ok = np.isfinite(feet[:, 0])
        for p in np.unique(np.round(feet[ok], 9), axis=0):
            sf = terrain.surface_at(p[0], p[1])
            zerr = max(zerr, abs(p[2] - sf.z))
            k = int(np.argmin([np.hypot(*(plan.nominal[i] - p[:2])) if plan.sides[i] == side
                               else np.inf for i in range(len(plan.sides))]))
            want = plan.surfaces[k]
            if want is not None and want.bounded:
                out_s = max(out_s, np.max(np.array(want.lo) - p[:2]),
                            np.max(p[:2] - np.array(want.hi)))
            lo, hi = plan.regions[k]
            out_r = max(out_r, np.max(lo - p[:2]), np.max(p[:2] - hi))
    return zerr, out_s, out_r


@pytest.mark.parametrize("mode", ["cop+cmp", "cop+steps+cmp"])
@pytest.mark.parametrize("name", ["stairs_up", "stairs_down", "stepping_stones"])
def test_reduced_model_walks_the_terrain(name, mode):
    s = load_scenario(name)
    s.mpc.mode = mode
    s.push.force = [0.0, 0.0]
    run = run_lipm(s)
    log = make_log(run)
    assert not bool(log["fell"]), f"{name} {mode}: fell at {float(log['fell_at']):.2f} s"
    plan = run["plan"]
    com = log["com"]
    assert com[-1, 0] > plan.nominal[-1, 0] - 0.1, "did not reach the last footstep"
    final = 0.5 * (plan.heights[-1] + plan.heights[-2])      # the final stance's mean
    assert com[-1, 2] == pytest.approx(s.height.com_height + final, abs=1e-6)
    zerr, out_s, out_r = _feet_on_surfaces(run, plan)
    assert zerr < 1e-9, f"a foot {zerr:.3f} m off the terrain's height"
    assert out_s <= -s.terrain.region_margin + 1e-9, f"a foot {out_s:.4f} m past its surface's edge"
    assert out_r <= 1e-12, f"a foot {out_r:.4f} m outside its region"


@pytest.mark.parametrize("mode,push,axis", [
    ("cop+steps", [400.0, 0.0], 0), ("cop+steps", [0.0, 300.0], 1),
    ("cop+steps+cmp", [550.0, 0.0], 0), ("cop+steps+cmp", [0.0, 420.0], 1)])
def test_steps_stay_in_their_regions_under_a_push(mode, push, axis):
    """paper_comparison with a region on its first footstep: a push that moves the
    step 13-17 cm without it (forward to x 0.43-0.45, sideways to y 0.26-0.27) puts it
    on the region's edge and no farther."""
    s = load_scenario("paper_comparison")
    s.mpc.mode = mode
    s.push.force = push
    s.gait.footsteps[0].region = [0.25, 0.38, 0.05, 0.20]
    run = run_lipm(s)
    plan = run["plan"]
    assert plan.has_regions and run["tick"].builder.terrain_rows
    fin = make_log(run)["footsteps_final"][:, :2]
    lo, hi = plan.regions[2:, 0], plan.regions[2:, 1]
    assert np.all(fin >= lo) and np.all(fin <= hi), "a footstep outside its region"
    edge = (0.38, 0.20)[axis]
    assert fin[0, axis] == pytest.approx(edge, abs=1e-9), fin[0]
    _, _, out_r = _feet_on_surfaces(run, plan)
    assert out_r <= 1e-12


def test_stone_reference_is_the_stone_centre():
    """On stones smaller than the foot the CoP reference does not follow the footstep
    slot (the foot covers the stone wherever it is on it): no slot weight, and the
    reference in a single support on stone k is that stone's centre."""
    s, plan = _plan("stepping_stones")
    b = ProblemBuilder(s, plan, HeightPlan.from_scenario(s, plan))
    t = float(plan.liftoff[0]) + 0.1
    psi0 = np.zeros((2, 5))
    d = b.build(t, psi0, plan.nominal.copy())
    assert np.all(d.Rw == 0.0)
    times = t + b.offsets
    for k, tk in enumerate(times):
        sup = plan.support(float(tk))
        if len(sup) == 1 and abs(tk - plan.phase(float(tk)).t0) > 1e-6:
            sf = plan.surfaces[sup[0]]
            if sf.bounded and sup[0] >= 2:
                assert d.r0[k] == pytest.approx(0.5 * (np.array(sf.lo) + np.array(sf.hi)))


def test_side_view_beside_the_top_view(tmp_path):
    import matplotlib.pyplot as plt

    from drake_dcm.evaluation import plots
    from drake_dcm.evaluation.log import footholds_from_log
    s = load_scenario("stairs_up")
    run = run_lipm(s)
    log, plan = make_log(run), run["plan"]
    path = tmp_path / "stairs.png"
    plots.plot_run(log, plan, str(path))
    assert path.stat().st_size > 10_000
    fig, ax = plt.subplots()
    taken = footholds_from_log(log, plan)
    plots._side_view(ax, log, plan, taken, log["sole_half_size"])
    lines = {ln.get_label(): ln for ln in ax.get_lines()}
    com = lines["CoM"].get_xydata()
    assert np.array_equal(com[:, 1], log["com"][:, 2])
    x, z = lines["terrain under the left feet"].get_xydata().T
    assert np.allclose(z, [plan.terrain.height_at(v, 0.1) for v in x])
    assert z.max() == pytest.approx(0.60) and z.min() == pytest.approx(0.0)
    # one bar per foothold, at its height
    bars = [ln.get_xydata() for ln in ax.get_lines() if len(ln.get_xydata()) == 2]
    assert sorted(round(b[0, 1], 9) for b in bars) == sorted(np.round(plan.heights, 9))
    plt.close(fig)


def _over(xy, foot, surface) -> bool:
    """Whether a sole at xy rests over ``surface``: wholly on it, or, on a stone smaller
    than the sole, with its centre on the stone (the sole covers it)."""
    from drake_dcm.systems.swing_foot_trajectory import _within
    if _within(xy, foot, surface)[0]:
        return True
    small = surface.bounded and np.any(np.subtract(surface.hi, surface.lo) < 2 * foot)
    return bool(small and np.all(xy[0] >= surface.lo) and np.all(xy[0] <= surface.hi))


@pytest.mark.parametrize("name,j", [("stairs_up", 0), ("stairs_up", 1), ("stairs_down", 0),
                                    ("stairs_down", 2), ("stepping_stones", 2)])
def test_swing_path_clears_the_edges(name, j):
    """The swing foot's path over the terrain: its sole, widened by the clearance, stays
    the clearance above every higher surface it passes over (not over its start or end
    surface), and it starts and ends on the two footholds."""
    from drake_dcm.systems.swing_foot_trajectory import (swing_point, terrain_profile,
                                                         terrain_swing_point)
    s, plan = _plan(name)
    k = 2 + j
    prev = max(i for i in range(k) if plan.sides[i] == plan.sides[k])
    p0 = np.r_[plan.nominal[prev], plan.heights[prev]]
    p1 = np.r_[plan.nominal[k], plan.heights[k]]
    apex, clear = s.humanoid.swing.apex, s.humanoid.swing.edge_clearance
    prof = terrain_profile(plan.terrain, p0, p1, plan.sole_half, apex, clear)
    foot = plan.sole_half + clear
    ends = (plan.terrain.surface_at(*p0[:2]), plan.terrain.surface_at(*p1[:2]))
    low = min(p0[2], p1[2])
    worst = -np.inf
    for sv in np.linspace(0.0, 1.0, 401):
        p, _ = (swing_point(p0, p1, sv, plan.ssp, apex) if prof is None
                else terrain_swing_point(p0, p1, sv, plan.ssp, prof))
        xy = p[None, :2]
        env = plan.terrain.footprint_max(xy, foot)[0]
        if env > low + 1e-6 and not any(_over(xy, foot, e) for e in ends):
            worst = max(worst, env + clear - p[2])
    assert worst <= 2e-3, f"the sole passes {worst:.3f} m below the clearance over an edge"
    a, _ = terrain_swing_point(p0, p1, 0.0, plan.ssp, prof) if prof else swing_point(p0, p1, 0.0, plan.ssp, apex)
    b, _ = terrain_swing_point(p0, p1, 1.0, plan.ssp, prof) if prof else swing_point(p0, p1, 1.0, plan.ssp, apex)
    assert a == pytest.approx(p0) and b == pytest.approx(p1)
    if name.startswith("stairs") and j < 2:
        assert prof is not None, "a swing over a stair edge planned as the plain bump"


def test_humanoid_climbs_two_stairs():
    """The shipped humanoid up the first two treads of stairs_up (0.15 m each), no push:
    it does not fall, each foot lands within 3 cm of its footstep and on its tread, and
    it ends captured, standing on the second tread."""
    from drake_dcm.config.humanoid import humanoid_scenario
    from drake_dcm.evaluation.humanoid_metrics import humanoid_summary, touchdown_errors
    from drake_dcm.simulation.humanoid import run_humanoid
    s = load_scenario("stairs_up")
    s.gait.footsteps = s.gait.footsteps[:4]
    s.gait.final_dsp = 0.8
    s.sim.settle_time = 0.4
    s.push.force = [0.0, 0.0]
    log = run_humanoid(s)
    s_run, notes = humanoid_scenario(s)
    plan = FootstepPlan.from_scenario(s_run)
    sm = humanoid_summary(log, plan, s_run, notes)
    assert not bool(log["fell"]), f"fell at {float(log['fell_at'])}"
    err = touchdown_errors(log, plan, commit=float(log["retarget_until"]))
    assert np.all(np.isfinite(err)) and np.all(err < 0.03), err
    assert sm["wbc_failures"] == 0 and sm["recovered"]
    for side in ("left", "right"):
        sole = log[f"{side}_sole"][-1]
        assert sole[2] == pytest.approx(0.30, abs=5e-3), f"the {side} sole ends at z {sole[2]:.3f}"
        assert plan.terrain.surface_at(sole[0], sole[1]).box == 1

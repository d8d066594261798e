"""The paper's figures from a run log: top view (and, over terrain, the side view),
per-axis time series, Hdot. A log whose MPC adapted the step timing (``mpc_timing``
off the plan's) shows the touchdowns on the time series: the plan's dashed, the
adapted ones (the MPC's last timeline) solid."""
from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Rectangle  # noqa: E402

from drake_dcm.evaluation.log import footholds_from_log  # noqa: E402


def _feet(ax, steps, half, label=None, **kw):
    for i, (x, y) in enumerate(steps):
        ax.add_patch(Rectangle((x - half[0], y - half[1]), 2 * half[0], 2 * half[1],
                               label=label if i == 0 else None, **kw))


def plot_run(log: dict, plan, path: str, title: str = "") -> None:
    half = log["foot_half_size"]
    t = log["t"]
    fig = plt.figure(figsize=(12, 11), constrained_layout=True)
    gs = fig.add_gridspec(4, 2, height_ratios=[1.3, 1, 1, 0.7])
    terrain = getattr(plan, "terrain", None)
    uneven = terrain is not None and (not terrain.flat or plan.uneven)
    top = fig.add_subplot(gs[0, 0] if uneven else gs[0, :])
    sole = log.get("sole_half_size", half)
    taken = footholds_from_log(log, plan)
    if uneven:
        _boxes_top(top, terrain)
        _side_view(fig.add_subplot(gs[0, 1]), log, plan, taken, sole)
    _feet(top, taken, sole, facecolor="mistyrose", edgecolor="none", alpha=0.8, label="sole")
    _feet(top, taken, half, facecolor="0.8", edgecolor="0.4", alpha=0.6, label="contact surface")
    _feet(top, log["footsteps_planned"][:, :2], half, facecolor="none", edgecolor="tab:red",
          linestyle="--", label="planned footsteps")

    top.plot(log["com"][:, 0], log["com"][:, 1], "k", lw=1.5, label="CoM")
    top.plot(log["dcm"][:, 0], log["dcm"][:, 1], "tab:blue", lw=1.2, label="DCM")
    top.plot(log["cop"][:, 0], log["cop"][:, 1], "tab:green", lw=1, label="CoP")
    top.plot(log["cmp"][:, 0], log["cmp"][:, 1], "tab:orange", lw=1, ls="--", label="CMP")
    push = np.linalg.norm(log["force"][:, :2], axis=1) > 0
    if np.any(push):
        i = np.argmax(push)
        f = log["force"][i, :2]
        c = log["com"][i, :2]
        top.annotate("", xy=c, xytext=c - 0.15 * f / np.linalg.norm(f),
                     arrowprops=dict(arrowstyle="->", color="m", lw=2))
        top.text(*(c - 0.17 * f / np.linalg.norm(f)), f"{np.linalg.norm(f):.0f} N", color="m")
    top.set_aspect("equal")
    top.set_xlabel("x [m]"); top.set_ylabel("y [m]")
    top.legend(loc="upper left", fontsize=8, ncol=3)
    top.set_title(title or "top view")
    labels = ("x", "y")
    for k in range(2):
        ax = fig.add_subplot(gs[1, k])
        ax.plot(t, log["com"][:, k], "k", label="CoM")
        ax.plot(t, log["dcm"][:, k], "tab:blue", label="DCM")
        ax.plot(t, log["cop"][:, k], "tab:green", label="CoP")
        ax.plot(t, log["cmp"][:, k], "tab:orange", ls="--", label="CMP")
        _shade_push(ax, t, push)
        _touchdowns(ax, log, plan)
        ax.set_xlabel("t [s]"); ax.set_ylabel(f"{labels[k]} [m]")
        ax.legend(fontsize=8)
    ax = fig.add_subplot(gs[2, 0])
    ax.plot(t, log["hdot"][:, 0], label="Hdot_x")
    ax.plot(t, log["hdot"][:, 1], label="Hdot_y")
    _shade_push(ax, t, push)
    ax.set_xlabel("t [s]"); ax.set_ylabel("centroidal Hdot [N.m]"); ax.legend(fontsize=8)
    ax = fig.add_subplot(gs[2, 1])
    tau = adapted_timing(log, plan)
    n = plan.n_steps
    _push_zoom(ax, log, plan if tau is None else plan.with_timing(tau[:n], tau[n:]), push)
    _touchdowns(ax, log, plan)
    ax = fig.add_subplot(gs[3, :])
    ax.plot(log["mpc_t"], 1e3 * log["mpc_solve_s"], ".", ms=2)
    ax.set_xlabel("t [s]"); ax.set_ylabel("MPC solve [ms]")
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _boxes_top(ax, terrain):
    """The terrain boxes' tops in the top view, darker the higher."""
    tops = [b.top for b in terrain.boxes]
    span = max(max(tops) - terrain.floor, 1e-9)
    for i, b in enumerate(terrain.boxes):
        shade = 0.25 + 0.5 * (b.top - terrain.floor) / span
        ax.add_patch(Rectangle(b.lo, b.hi[0] - b.lo[0], b.hi[1] - b.lo[1],
                               facecolor=plt.cm.YlOrBr(shade), edgecolor="0.5", lw=0.5,
                               alpha=0.5, zorder=0, label="terrain" if i == 0 else None))
        # its outline over the feet drawn later: whether a foot overhangs its stone
        ax.add_patch(Rectangle(b.lo, b.hi[0] - b.lo[0], b.hi[1] - b.lo[1], facecolor="none",
                               edgecolor="saddlebrown", lw=0.8, zorder=3))


def _side_view(ax, log, plan, taken, sole):
    """x against z: the terrain under each foot line (the left feet's y and the right
    feet's), the footholds at their heights, the CoM and the vertical DCM
    (z + z_dot / omega)."""
    terrain = plan.terrain
    xs = np.concatenate([taken[:, 0], log["com"][:, 0]])
    x0, x1 = float(xs.min()) - 0.3, float(xs.max()) + 0.3
    for side, col in (("left", "tab:blue"), ("right", "tab:red")):
        ys = [taken[i, 1] for i, sd in enumerate(plan.sides) if sd == side]
        x, z = terrain.profile(x0, x1, float(np.median(ys)))
        ax.fill_between(x, terrain.floor - 0.05, z, step=None, color=col, alpha=0.12, lw=0)
        ax.plot(x, z, color=col, lw=0.8, alpha=0.7, label=f"terrain under the {side} feet")
    for i, (p, sd) in enumerate(zip(taken, plan.sides)):
        z = plan.heights[i]
        ax.plot([p[0] - sole[0], p[0] + sole[0]], [z, z], color="tab:blue" if sd == "left"
                else "tab:red", lw=3, solid_capstyle="butt",
                label="footholds" if i == 0 else None)
    ax.plot(log["com"][:, 0], log["com"][:, 2], "k", lw=1.5, label="CoM")
    ax.plot(log["dcm"][:, 0], log["dcm"][:, 2], "tab:blue", lw=1.0, ls="--",
            label="DCM (vertical: z + z_dot/omega)")
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]"); ax.set_ylabel("z [m]")
    ax.legend(loc="upper left", fontsize=7)
    ax.set_title("side view")


def _push_zoom(ax, log, plan, push):
    """The push along its direction: the CoP held on the support's edge while the
    CMP leaves it (the paper's Fig. 2 story); the support on ``plan``'s timeline (the
    one walked)."""
    t = log["t"]
    if not np.any(push):
        ax.set_axis_off()
        return
    i0 = int(np.argmax(push))
    f = log["force"][i0, :2]
    k = int(np.argmax(np.abs(f)))
    sel = (t >= t[i0] - 0.2) & (t <= t[i0] + 0.8)
    for key, style, label in (("dcm", "tab:blue", "DCM"), ("cop", "tab:green", "CoP"),
                              ("cmp", "tab:orange", "CMP"), ("com", "k", "CoM")):
        ax.plot(t[sel], log[key][sel, k], color=style, label=label,
                ls="--" if key == "cmp" else "-")
    edges = []
    for tk in t[sel][::20]:
        poly = plan.support_polygon(tk, footholds_from_log(log, plan))
        edges.append((tk, poly[:, k].min(), poly[:, k].max()))
    edges = np.array(edges)
    ax.fill_between(edges[:, 0], edges[:, 1], edges[:, 2], color="0.85", label="support", step="mid")
    _shade_push(ax, t, push)
    ax.set_xlabel("t [s]"); ax.set_ylabel(f"{'xy'[k]} [m] around the push")
    ax.legend(fontsize=7, ncol=3)


def adapted_timing(log: dict, plan):
    """The timeline walked, [liftoff, touchdown] per footstep (the MPC's last), or None
    when the log has no MPC timeline or it is the plan's."""
    tim = np.asarray(log.get("mpc_timing", ()), dtype=float)
    if tim.ndim == 2:
        tim = tim[np.all(np.isfinite(tim), axis=1)]      # (ticks that carried none)
    if tim.ndim != 2 or not len(tim) or not plan.n_steps:
        return None
    planned = np.asarray(log.get("timing_planned", plan.timing))
    if np.allclose(planned, tim[-1], rtol=0.0, atol=1e-9):
        return None
    return tim[-1]


def _touchdowns(ax, log, plan):
    """The touchdowns as vertical lines within the axes' time span: the plan's dashed,
    the adapted ones solid."""
    tau = adapted_timing(log, plan)
    if tau is None:
        return
    n = plan.n_steps
    lo, hi = ax.get_xlim()
    planned = np.asarray(log.get("timing_planned", plan.timing))[n:]
    for times, ls, label in ((planned, "--", "touchdown planned"),
                             (tau[n:], "-", "touchdown adapted")):
        shown = [td for td in times if lo <= td <= hi]
        for i, td in enumerate(shown):
            ax.axvline(td, color="tab:purple", lw=0.9, ls=ls, alpha=0.8,
                       label=label if i == 0 else None)
    ax.set_xlim(lo, hi)
    ax.legend(fontsize=7, ncol=2)


def _shade_push(ax, t, push):
    if np.any(push):
        ax.axvspan(t[np.argmax(push)], t[len(push) - 1 - np.argmax(push[::-1])], color="m", alpha=0.15)


def plot_sweep(table: dict, directions, starts, path: str, title: str = "") -> None:
    """Bars: max recovered force per mode and direction, the capturability limit on top;
    with several push starts, max force against push start."""
    modes = list(table)
    several = len(starts) > 1
    fig, axes = plt.subplots(1, 2 if several else 1, figsize=(13 if several else 8, 4.5),
                             constrained_layout=True, squeeze=False)
    ax = axes[0, 0]
    key = f"{starts[0]:.3f}"
    width = 0.8 / len(modes)
    x = np.arange(len(directions))
    for i, m in enumerate(modes):
        vals = [table[m][d][key]["max_force_N"] for d in directions]
        lims = [table[m][d][key]["capturability_limit_N"] or np.nan for d in directions]
        xi = x - 0.4 + width * (i + 0.5)
        bars = ax.bar(xi, vals, width * 0.9, label=m)
        ax.hlines(lims, xi - width * 0.45, xi + width * 0.45, colors=bars[0].get_facecolor(),
                  linestyles="-", lw=3, alpha=0.5)
        ax.plot(xi, lims, "k_", ms=12)
    ax.plot([], [], "k_", ms=12, label="capturability limit")
    ax.set_xticks(x, directions)
    ax.set_ylabel("max recovered push [N]")
    ax.set_title(f"{title} push at {starts[0]:.2f} s")
    ax.legend(fontsize=8)
    if several:
        ax = axes[0, 1]
        for m in modes:
            for d in directions:
                ax.plot(starts, [table[m][d][f"{st:.3f}"]["max_force_N"] for st in starts], "o-",
                        label=f"{m} {d}", ms=3)
        ax.set_xlabel("push start [s]"); ax.set_ylabel("max recovered push [N]")
        ax.legend(fontsize=6, ncol=2)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_diagnosis(log: dict, d: dict, path: str, window=None) -> None:
    """The planned and realised signals of a humanoid run (``d``:
    :func:`drake_dcm.evaluation.diagnosis.diagnose_log`): DCM and CoP, CMP, angular
    momentum (with the bodies that carry it) and its rate, the footsteps and the swing
    foot, the contact force and the tilt, the torque and joint-range margins; the
    divergence events as vertical lines. ``window`` (t0, t1): the time span drawn
    (default: from 0.3 s before the first divergence, or the push, to the run's end)."""
    t = np.asarray(log["t"])
    mt = np.asarray(log["mpc_t"])
    k = np.clip(np.searchsorted(mt, t, side="right") - 1, 0, len(mt) - 1)
    if window is None:
        t0 = d["first"]["t"] if d["first"] is not None else (d["push_start"] or 0.0)
        t0 = max(0.0, min(t0, d["push_start"] or t0) - 0.3)
        window = (t0, min(float(t[-1]), t0 + 2.0))
    sel = (t >= window[0]) & (t <= window[1])
    ts = t[sel]
    fig, axes = plt.subplots(4, 2, figsize=(14, 13), sharex=True, constrained_layout=True)
    hmax = float(log.get("mpc_h_max", np.nan))
    hdmax = float(log.get("mpc_hdot_max", np.nan))

    def pl(ax, y, label, **kw):
        ax.plot(ts, np.asarray(y)[sel], label=label, lw=kw.pop("lw", 1.0), **kw)
    # row 0: DCM and CoP per axis (x solid, y dashed)
    for j, ls in ((0, "-"), (1, "--")):
        c = "xy"[j]
        ax = axes[0, 0]
        pl(ax, log["dcm"][:, j], f"DCM {c}", color="tab:blue", ls=ls)
        pl(ax, np.asarray(log["mpc_desired_dcm"])[k, j], f"planned DCM {c}", color="tab:blue",
           ls=ls, alpha=0.45, lw=2.5)
        ax = axes[0, 1]
        pl(ax, log["cop"][:, j], f"CoP {c}", color="tab:green", ls=ls)
        pl(ax, np.asarray(log["mpc_desired_cop"])[k, j], f"planned CoP {c}", color="tab:green",
           ls=ls, alpha=0.45, lw=2.5)
        pl(ax, d["qp_cop"][:, j], f"QP CoP {c}", color="k", ls=ls, lw=0.7)
        ax = axes[1, 0]
        pl(ax, log["cmp"][:, j], f"CMP {c}", color="tab:orange", ls=ls)
        pl(ax, np.asarray(log["mpc_desired_cmp"])[k, j], f"planned CMP {c}", color="tab:orange",
           ls=ls, alpha=0.45, lw=2.5)
        if "cmp_command" in log:
            pl(ax, log["cmp_command"][:, j], f"commanded CMP {c}", color="k", ls=ls, lw=0.7)
    axes[0, 0].set_ylabel("DCM [m]")
    axes[0, 1].set_ylabel("CoP [m]")
    axes[1, 0].set_ylabel("CMP [m]")
    # row 1 right: angular momentum and its split
    ax = axes[1, 1]
    for j, ls in ((0, "-"), (1, "--")):
        c = "xy"[j]
        pl(ax, log["angular_momentum"][:, j], f"L {c}", color="tab:purple", ls=ls)
        pl(ax, np.asarray(log["mpc_desired_h"])[k, j], f"planned H {c}", color="tab:purple",
           ls=ls, alpha=0.45, lw=2.5)
        pl(ax, d["split"]["upper body"][:, j], f"upper body {c}", color="tab:cyan", ls=ls, lw=0.8)
        pl(ax, d["split"]["legs"][:, j], f"legs {c}", color="tab:brown", ls=ls, lw=0.8)
    if np.isfinite(hmax):
        ax.axhline(hmax, color="0.5", lw=0.6)
        ax.axhline(-hmax, color="0.5", lw=0.6)
    ax.set_ylabel("angular momentum [N.m.s]")
    # row 2: Hdot, footsteps and swing
    ax = axes[2, 0]
    n = len(t)
    w = max(1, int(round(0.02 / max(float(np.median(np.diff(t))), 1e-6))))
    kern = np.ones(w) / w
    for j, ls in ((0, "-"), (1, "--")):
        c = "xy"[j]
        pl(ax, np.asarray(log["mpc_desired_hdot"])[k, j], f"planned Hdot {c}", color="tab:red",
           ls=ls, alpha=0.45, lw=2.5)
        if "hdot3" in log:
            pl(ax, np.convolve(log["hdot3"][:, j], kern, mode="same"), f"QP Hdot {c}",
               color="k", ls=ls, lw=0.7)
        contact = np.asarray(log["hdot_measured"])[:, j] - d["push_moment"][:, j]
        pl(ax, np.convolve(contact, kern, mode="same")[:n], f"contact moment {c}",
           color="tab:red", ls=ls)
    if np.isfinite(hdmax):
        ax.axhline(hdmax, color="0.5", lw=0.6)
        ax.axhline(-hdmax, color="0.5", lw=0.6)
    ax.set_ylabel("Hdot [N.m] (20 ms mean)")
    ax = axes[2, 1]
    steps = np.asarray(log["mpc_footsteps"])[k].reshape(n, -1, 3)
    tgt = np.asarray(log["swing_foot_target"])
    for f, (side, col) in enumerate((("left", "tab:blue"), ("right", "tab:red"))):
        sole = np.asarray(log[f"{side}_sole"])
        pl(ax, sole[:, 0], f"{side} sole x", color=col)
        pl(ax, tgt[:, 6 * f], f"{side} target x", color=col, ls=":", lw=1.5)
        pl(ax, sole[:, 1], f"{side} sole y", color=col, ls="--")
    for j in range(steps.shape[1]):
        pl(ax, steps[:, j, 0], "MPC footsteps x" if j == 0 else None, color="0.3", lw=0.6)
        pl(ax, steps[:, j, 1], "MPC footsteps y" if j == 0 else None, color="0.3", lw=0.6,
           ls="--")
    ax.set_ylabel("feet [m]")
    # row 3: forces and tilt; limits
    ax = axes[3, 0]
    mg = float(log.get("mass", 1.0)) * 9.81
    if "normal_force" in log:
        pl(ax, np.asarray(log["normal_force"]) / mg, "normal force / weight", color="k")
    pl(ax, d["qp_fz"] / mg, "QP normal force / weight", color="0.5", lw=2, alpha=0.6)
    if "torso_tilt" in log:
        ax2 = ax.twinx()
        ax2.plot(ts, np.degrees(log["torso_tilt"][sel]), color="tab:olive", label="torso tilt")
        ax2.plot(ts, np.degrees(log["pelvis_tilt"][sel]), color="tab:olive", ls="--",
                 label="base tilt")
        ax2.set_ylabel("tilt [deg]")
        ax2.legend(fontsize=7, loc="upper right")
    ax.set_ylim(0.0, 2.0)
    ax.set_ylabel("force share")
    ax = axes[3, 1]
    pl(ax, d["series"]["torque"]["value"], "largest |tau| / limit", color="tab:red")
    pl(ax, -d["series"]["joint_limit"]["value"], "least joint range left [rad]",
       color="tab:blue")
    pl(ax, d["series"]["slip"]["value"] * 10, "stance drift x 10 [m]", color="tab:green")
    ax.set_ylim(-0.05, 1.2)
    ax.set_ylabel("margins")
    for ax in axes.ravel():
        for e in d["events"]:
            if window[0] <= e["t"] <= window[1]:
                ax.axvline(e["t"], color="r" if e is d["first"] else "0.6", lw=0.7, ls=":")
        if d["push_start"] is not None:
            ax.axvspan(d["push_start"], d["push_start"] + float(log.get("push_duration", 0.0)),
                       color="m", alpha=0.1)
        ax.legend(fontsize=6, ncol=3, loc="upper left")
    for e in d["events"]:
        if window[0] <= e["t"] <= window[1]:
            axes[0, 0].annotate(e["channel"], (e["t"], 1.0), xycoords=("data", "axes fraction"),
                                fontsize=6, rotation=90, va="top", color="r" if e is d["first"]
                                else "0.4")
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    first = d["first"]
    fig.suptitle(f"{d['scenario']} ({d['robot']}): planned against realised"
                 + (f"; first divergence {first['channel']} at {first['t']:.3f} s" if first else ""))
    fig.savefig(path, dpi=100)
    plt.close(fig)

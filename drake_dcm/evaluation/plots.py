"""The paper's figures from a run log: top view, per-axis time series, Hdot."""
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
    top = fig.add_subplot(gs[0, :])
    sole = log.get("sole_half_size", half)
    taken = footholds_from_log(log, plan)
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
        ax.set_xlabel("t [s]"); ax.set_ylabel(f"{labels[k]} [m]")
        ax.legend(fontsize=8)
    ax = fig.add_subplot(gs[2, 0])
    ax.plot(t, log["hdot"][:, 0], label="Hdot_x")
    ax.plot(t, log["hdot"][:, 1], label="Hdot_y")
    _shade_push(ax, t, push)
    ax.set_xlabel("t [s]"); ax.set_ylabel("centroidal Hdot [N.m]"); ax.legend(fontsize=8)
    ax = fig.add_subplot(gs[2, 1])
    _push_zoom(ax, log, plan, push)
    ax = fig.add_subplot(gs[3, :])
    ax.plot(log["mpc_t"], 1e3 * log["mpc_solve_s"], ".", ms=2)
    ax.set_xlabel("t [s]"); ax.set_ylabel("MPC solve [ms]")
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _push_zoom(ax, log, plan, push):
    """The push along its direction: the CoP held on the support's edge while the
    CMP leaves it (the paper's Fig. 2 story)."""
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

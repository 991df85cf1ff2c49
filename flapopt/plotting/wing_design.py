"""Figures of the wing co-design and the scale study (matplotlib, Agg). Each function writes one PNG."""

from __future__ import annotations

import math
import pathlib

from flapopt.plotting import legend_if_any, reference_line, save_figure


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: pathlib.Path) -> str:
    """Lay out and write the figure whole or not at all (:func:`flapopt.plotting.save_figure`)."""
    fig.tight_layout()
    return save_figure(fig, path, dpi=110)


def plot_mass_curves(out: pathlib.Path, curves: dict, *, references: dict | None = None) -> str:
    """P_RMS against wing mass, one curve per material (membrane thickness fixed along the box, the rest
    re-optimised; stable points filled, unstable open), with the reference optima as horizontal lines.

    Parameters
    ----------
    curves : dict
        material -> rows of :func:`flapopt.design.wing_design_search.mass_curve`.
    references : dict, optional
        label -> P_RMS (W), e.g. the rigid and the abstract-ω₁ optima of the reference wing.
    """
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    for i, (mat, rows) in enumerate(curves.items()):
        ok = [r for r in rows if r.get("power_rms_W") is not None]
        m = [1e6 * r["wing_mass_kg"] for r in ok]
        p = [r["power_rms_W"] for r in ok]
        ax.plot(m, p, "-", color=f"C{i}", lw=1, label=mat)
        ax.plot([x for x, r in zip(m, ok, strict=True) if r["stable"]],
                [y for y, r in zip(p, ok, strict=True) if r["stable"]], "o", color=f"C{i}", ms=4)
        ax.plot([x for x, r in zip(m, ok, strict=True) if not r["stable"]],
                [y for y, r in zip(p, ok, strict=True) if not r["stable"]], "o", mfc="none", color=f"C{i}", ms=4)
    for j, (label, p) in enumerate((references or {}).items()):
        ax.axhline(p, color="k", lw=0.8, ls=("--", ":", "-.")[j % 3], label=label)
    ax.set(xlabel="wing mass (mg)", ylabel="RMS power, one wing (W)",
           title="co-design: P_RMS vs wing mass (filled: stable, open: unstable)")
    ax.legend(fontsize=7)
    return _save(fig, out / "power_vs_wing_mass.png")


def plot_strain_front(out: pathlib.Path, rows: list[dict], material: str) -> str:
    """The ε-constraint Pareto front: P_RMS against strain margin (1 − peak/limit)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(5.6, 4.0))
    ok = [r for r in rows if r.get("power_rms_W") is not None]
    ax.plot([r["strain_margin"] for r in ok], [r["power_rms_W"] for r in ok], "o-")
    failed = [r for r in ok if not r["success"]]
    ax.plot([r["strain_margin"] for r in failed], [r["power_rms_W"] for r in failed], "rx", ms=8,
            label="not a success")
    legend_if_any(ax, fontsize=7)
    ax.set(xlabel="strain margin 1 − peak/limit (worse of membrane, strut)", ylabel="RMS power, one wing (W)",
           title=f"Pareto front, {material} (x: not a success)")
    return _save(fig, out / "pareto_power_vs_strain_margin.png")


def plot_search_convergence(out: pathlib.Path, curves: dict, *, starts: dict | None = None,
                            confirm: int | None = None) -> str:
    """The co-design search's convergence: the best stable P_RMS found against the number of starts, per material.

    Parameters
    ----------
    curves : dict
        material -> best stable P_RMS (W, NaN before the first stable start) after each start
        (``best_power_by_start`` of :func:`flapopt.design.wing_design_search.search_report`).
    starts : dict, optional
        material -> each start's P_RMS (W, NaN if not stable; ``power_by_start``), drawn as dots.
    confirm : int, optional
        The stopping rule's count, for the title.
    """
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    for i, (mat, ys) in enumerate(curves.items()):
        xs = list(range(1, len(ys) + 1))
        ax.step(xs, ys, where="post", color=f"C{i}", lw=1.4, label=f"{mat}: best so far ({len(ys)} starts)")
        pts = [(x, y) for x, y in zip(xs, (starts or {}).get(mat, []), strict=False) if y == y]
        if pts:
            ax.plot(*zip(*pts, strict=True), ".", color=f"C{i}", ms=5, alpha=0.5)
    ax.ticklabel_format(axis="y", useOffset=False)
    ys = [y for v in (*curves.values(), *(starts or {}).values()) for y in v if y == y]
    if ys and max(ys) - min(ys) < 1e-3 * max(ys):  # one design only: a readable ±1 % window, not round-off
        mid = 0.5 * (max(ys) + min(ys))
        ax.set_ylim(0.99 * mid, 1.01 * mid)
    rule = f"stopped at {confirm} starts on the best" if confirm else "every start of the grid"
    ax.set(xlabel="starts solved (dots: each stable start)", ylabel="RMS power, one wing (W)",
           title=f"co-design search convergence ({rule})")
    legend_if_any(ax, fontsize=7)
    return _save(fig, out / "search_convergence.png")


def plot_scale_study(out: pathlib.Path, rows: list[dict]) -> str:
    """The scale study: saving against the rigid optimum and ω/ω₁, per insect, abstract and buildable."""
    plt = _plt()
    fig, ax = plt.subplots(1, 2, figsize=(9.6, 3.8))
    names = [r["insect"] for r in rows]
    x = list(range(len(rows)))
    for k, (key, label) in enumerate((("abstract", "own FE modes, ω₁ free"), ("buildable", "cuticle + vein"))):
        s = [100 * r[key]["saving"] if r[key].get("saving") is not None else math.nan for r in rows]
        ratio = [r[key].get("frequency_ratio", math.nan) for r in rows]
        ax[0].bar([i + 0.38 * (k - 0.5) for i in x], s, width=0.36, label=label)
        ax[1].plot(x, ratio, "o-", label=label)
    reference_line(ax[0], 0.0, "no saving", axis="y", color="k", lw=0.6, ls="-")
    ax[0].set(xticks=x, xticklabels=names, ylabel="power saving vs rigid optimum (%)",
              title="elastic benefit by size")
    ax[1].axhline(0.3, color="k", lw=0.6, ls="--", label="seed: ω/ω₁ ≤ 0.3")
    ax[1].set(xticks=x, xticklabels=names, ylabel="ω/ω₁ at the optimum", title="frequency ratio")
    for a in ax:
        legend_if_any(a, fontsize=7)
    return _save(fig, out / "scale_study.png")

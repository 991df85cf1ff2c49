"""The figures of flapopt.plotting.hover, .batch and .modes follow the rules of flapopt.plotting.

Rendered with the Agg backend on small data (a 64-sample wingbeat, a few sweep rows, a coarse plate):

* no legend entry for a series that is all NaN, and a legend on every panel that has labelled series;
* no axis label holding a code name (an underscore outside math text);
* harmonic spectra drawn as stems, not as connected lines;
* reference lines (``axhline`` / ``axvline``) labelled and in the legend;
* log axes whose visible tick labels do not overlap (minor labels off);
* figures written through the atomic writer: a failing write leaves nothing behind.

The checks are first shown to catch the defects on figures drawn the old way.
"""

from __future__ import annotations

import math
import re

import matplotlib
import numpy as np
import pytest

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.container import StemContainer  # noqa: E402

from flapopt import plotting  # noqa: E402
from flapopt.plotting import hover  # noqa: E402

# -- the checks ----------------------------------------------------------------------------------------

def _all_nan(artist) -> bool:
    return not plotting._drawn(artist)


def _legend_texts(ax) -> list[str]:
    leg = ax.get_legend()
    return [t.get_text() for t in leg.get_texts()] if leg is not None else []


def _reference_lines(ax) -> list:
    """The axhline / axvline lines of ``ax``: two points spanning the axes (0 to 1) in one coordinate."""
    out = []
    for line in ax.get_lines():
        x, y = (np.asarray(v, dtype=float) for v in line.get_data())
        if len(x) == 2 and ((x[0] == x[1] and list(y) == [0.0, 1.0]) or (y[0] == y[1] and list(x) == [0.0, 1.0])):
            out.append(line)
    return out


def legend_problems(fig) -> list[str]:
    bad = []
    for ax in fig.axes:
        if ax.get_label() == "<colorbar>":
            continue
        handles, labels = ax.get_legend_handles_labels()
        shown = _legend_texts(ax)
        for h, lab in zip(handles, labels, strict=True):
            parts = h.get_children() if isinstance(h, matplotlib.container.Container) else [h]
            if all(_all_nan(p) for p in parts) and lab in shown:
                bad.append(f"legend entry {lab!r} for an all-NaN series")
        if any(not all(_all_nan(p) for p in (h.get_children() if isinstance(h, matplotlib.container.Container)
                                             else [h])) for h in handles) and not shown:
            bad.append(f"a panel with labelled series and no legend ({ax.get_title()!r})")
        for line in _reference_lines(ax):
            if line.get_label().startswith("_") or line.get_label() not in shown:
                bad.append(f"an unlabelled reference line in {ax.get_title()!r}")
    return bad


def label_problems(fig) -> list[str]:
    bad = []
    for ax in fig.axes:
        for label in (ax.get_xlabel(), ax.get_ylabel()):
            prose = re.sub(r"\$[^$]*\$", "", label)
            if "_" in prose:
                bad.append(f"axis label with a code name: {label!r}")
    return bad


def log_tick_problems(fig) -> list[str]:
    """Overlapping visible tick labels on a log axis (or minor labels shown at all)."""
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    bad = []
    for ax in fig.axes:
        for name, axis in (("x", ax.xaxis), ("y", ax.yaxis)):
            if axis.get_scale() != "log":
                continue
            lo, hi = sorted(getattr(ax, f"get_{name}lim")())
            ticks = [t for t in axis.get_major_ticks() + axis.get_minor_ticks()
                     if t.label1.get_visible() and t.label1.get_text()
                     and lo * (1 - 1e-9) <= t.get_loc() <= hi * (1 + 1e-9)]
            boxes = sorted((t.label1.get_window_extent(renderer) for t in ticks), key=lambda b: (b.x0, b.y0))
            for a, b in zip(boxes, boxes[1:], strict=False):
                if a.overlaps(b):
                    bad.append(f"overlapping tick labels on the {name} axis of {ax.get_title()!r}")
                    break
            if any(t.label1.get_text() for t in axis.get_minor_ticks() if t.label1.get_visible()
                   and lo <= t.get_loc() <= hi):
                bad.append(f"minor tick labels on the log {name} axis of {ax.get_title()!r}")
    return bad


def spectrum_problems(ax) -> list[str]:
    bad = []
    if not any(isinstance(c, StemContainer) for c in ax.containers):
        bad.append("the spectrum has no stems")
    for line in ax.get_lines():
        joined = line.get_linestyle() not in ("None", "", " ", "none")
        if joined and len(line.get_xdata()) > 2 and line not in _stem_lines(ax):
            bad.append(f"spectrum drawn as a connected line ({line.get_label()!r})")
    return bad


def _stem_lines(ax) -> list:
    return [c.baseline for c in ax.containers if isinstance(c, StemContainer)]


def all_problems(fig) -> list[str]:
    return legend_problems(fig) + label_problems(fig) + log_tick_problems(fig)


# -- the checks catch the old defects ------------------------------------------------------------------

def test_the_checks_catch_the_defects_of_figures_drawn_the_old_way():
    fig, ax = plt.subplots(1, 2)
    ax[0].plot([1, 2, 3], [1.0, 2.0, 3.0], label="data")
    ax[0].plot([1, 2, 3], [math.nan] * 3, label="all NaN")
    ax[0].axvline(2.0)
    ax[0].legend()
    ax[1].plot([40, 45, 50, 55], [0.051, 0.052, 0.055, 0.058], label="right panel")  # no legend
    ax[1].set_xscale("log")
    ax[1].set_yscale("log")
    ax[1].set_xlabel("actuator_stiffness")
    f = np.arange(8.0)
    ax[0].plot(f, f ** 2, "o-", label="spectrum")
    problems = all_problems(fig)
    assert any("all-NaN" in p for p in problems)
    assert any("no legend" in p for p in problems)
    assert any("unlabelled reference line" in p for p in problems)
    assert any("code name" in p for p in problems)
    assert any("minor tick labels" in p or "overlapping" in p for p in problems)
    assert spectrum_problems(ax[0])
    plt.close(fig)


def test_the_helpers_fix_them():
    fig, ax = plt.subplots(1, 2)
    ax[0].plot([1, 2, 3], [1.0, 2.0, 3.0], label="data")
    ax[0].plot([1, 2, 3], [math.nan] * 3, label="all NaN")
    plotting.reference_line(ax[0], 2.0, "reference")
    plotting.legend_if_any(ax[0])
    ax[1].plot([40, 45, 50, 55], [0.051, 0.052, 0.055, 0.058], label="right panel")
    plotting.log_axis(ax[1], "both")
    plotting.label_axis(ax[1], "actuator_stiffness_N_per_m", "outputs.power_rms_W")
    plotting.legend_if_any(ax[1])
    assert ax[1].get_xlabel() == "actuator stiffness (N/m)" and ax[1].get_ylabel() == "power RMS (W)"
    assert all_problems(fig) == []
    assert _legend_texts(ax[0]) == ["data", "reference"]
    fig2, ax2 = plt.subplots()
    ax2.plot([1, 2], [math.nan, math.nan], label="nothing")
    assert plotting.legend_if_any(ax2) is None and ax2.get_legend() is None  # no empty legend box
    plt.close(fig)
    plt.close(fig2)


@pytest.mark.parametrize("lo, hi", [(30.0, 500.0), (0.04, 0.07), (1e-3, 1e3), (2.0, 9.0), (1.0, 11.0)])
def test_log_axes_never_crowd(lo, hi):
    fig, ax = plt.subplots(figsize=(3.0, 2.5))
    x = np.geomspace(lo, hi, 20)
    ax.plot(x, x, label="x")
    plotting.log_axis(ax, "both")
    assert log_tick_problems(fig) == []
    labelled = [t for t in ax.xaxis.get_major_ticks() if t.label1.get_text() and lo <= t.get_loc() <= hi]
    assert len(labelled) >= 1  # something is still labelled
    plt.close(fig)


# -- the figures of flapopt.plotting.hover --------------------------------------------------------------

@pytest.fixture(scope="module")
def wingbeats():
    from flapopt.analysis.wingbeat import evaluate_wingbeat
    from flapopt.model.kinematics import Kinematics
    from flapopt.model.presets import hawkmoth_ch5

    moth = hawkmoth_ch5(natural_frequency_hz=84.6)
    kin = Kinematics.harmonic(roll_amplitude=math.radians(59.5), pitch_amplitude=math.radians(68.7),
                              pitch_phase=1.58, frequency=25.0)
    kw = {"body_mass": moth.body_mass, "n_times": 64, "with_rigid_reference": False}
    return (evaluate_wingbeat(moth.wing, kin, moth.coefficients, **kw),
            evaluate_wingbeat(moth.wing.rigid(), kin, moth.coefficients, **kw))


@pytest.fixture
def drawn(monkeypatch):
    """The figures the plotting functions write, kept open for inspection."""
    figs = []
    real = plotting.save_figure

    def keep(fig, path, **kw):
        figs.append(fig)
        return real(fig, path, **{**kw, "close": False})

    monkeypatch.setattr(hover, "save_figure", keep)
    yield figs
    for f in figs:
        plt.close(f)


def test_power_figures(wingbeats, drawn, tmp_path):
    el, rg = wingbeats
    files = hover.plot_power(tmp_path, el, rg, 25.0)
    assert [p.rsplit("/", 1)[-1] for p in files] == ["fig5_4_inertial_power.png", "fig5_5_power.png"]
    assert all((tmp_path / f).stat().st_size > 10_000 for f in files)
    for fig in drawn:
        assert all_problems(fig) == []
        left, right = fig.axes
        assert spectrum_problems(right) == []
        assert len([c for c in right.containers if isinstance(c, StemContainer)]) == 3
        caption = " ".join(t.get_text() for t in fig.texts)
        assert "negative" in caption and "drive supplies" in caption  # the sign of the mean power explained
        assert any("mean" in t for t in _legend_texts(left))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fig5_4_inertial_power.png", "fig5_5_power.png"]


def _sweep_rows(f_opt):
    f = np.geomspace(30.0, 500.0, 12)
    fixed = [{"natural_frequency_hz": x, "power_rms_W": 0.046 * (1 + 0.3 * abs(math.log(x / f_opt))),
              "compliance_ratio": 1.45 - 0.2 * abs(math.log(x / f_opt)), "success": True} for x in f]
    reopt = [dict(r, power_rms_W=0.98 * r["power_rms_W"]) for r in fixed]
    return fixed, reopt


def test_sweep_figure(drawn, tmp_path):
    fixed, reopt = _sweep_rows(83.07)
    hover.plot_sweep(tmp_path, fixed, reopt, 83.07)
    (fig,) = drawn
    assert all_problems(fig) == []
    for ax in fig.axes:
        assert ax.get_xscale() == "log"
        assert any("83.07" in t for t in _legend_texts(ax))  # the optimum's line says what it is
    assert any("Λ = 1" in t for t in _legend_texts(fig.axes[1]))


def test_a_sweep_without_compliance_ratios_has_no_legend_entry_for_it(drawn, tmp_path):
    fixed, reopt = _sweep_rows(83.07)
    for r in reopt:
        r["compliance_ratio"] = math.nan  # an all-NaN series on the right panel
    hover.plot_sweep(tmp_path, fixed, reopt, 83.07)
    (fig,) = drawn
    assert legend_problems(fig) == []
    right = _legend_texts(fig.axes[1])
    assert "kinematics re-optimised" not in right and "kinematics fixed at optimum" in right


def test_a_failed_figure_write_leaves_nothing(wingbeats, tmp_path, monkeypatch):
    el, rg = wingbeats

    def broken(self, target, **kw):
        with open(target, "wb") as fh:
            fh.write(b"half a png")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", broken)
    with pytest.raises(OSError, match="No space left"):
        hover.plot_power(tmp_path, el, rg, 25.0)
    assert list(tmp_path.iterdir()) == []  # no half file, no temporary file


# -- flapopt.plotting.batch and .modes -------------------------------------------------------------------

def _rows():
    rows = []
    for i, k in enumerate((10.0, 20.0, 50.0, 100.0, 200.0)):
        for s in range(3):
            rows.append({"success": not (i == 4 and s == 2), "objective": 1e-3 * (1 + (i - 2) ** 2) * (1 + 0.1 * s),
                         "params": {"actuator_stiffness_N_per_m": k},
                         "outputs": {"power_rms_W": 0.05 + 0.01 * i + 0.001 * s, "lift_to_weight": 1.0 + 0.01 * s}})
    return rows


@pytest.mark.parametrize("draw", ["objective", "pareto", "multistart", "histogram"])
def test_batch_plots(draw):
    from flapopt.plotting import batch

    rows = _rows()
    ax = {"objective": lambda: batch.plot_objective_vs(rows, "actuator_stiffness_N_per_m", key="outputs.power_rms_W"),
          "pareto": lambda: batch.plot_pareto(rows, "outputs.power_rms_W", "outputs.lift_to_weight",
                                              sense=("min", "max")),
          "multistart": lambda: batch.plot_multistart(rows, group_by="actuator_stiffness_N_per_m"),
          "histogram": lambda: batch.plot_multistart(rows)}[draw]()
    fig = ax.figure
    assert label_problems(fig) == [] and log_tick_problems(fig) == []
    if draw in ("objective", "pareto"):
        assert legend_problems(fig) == []
    if draw == "objective":
        assert ax.get_xlabel() == "actuator stiffness (N/m)" and ax.get_ylabel() == "power RMS (W)"
    if draw == "multistart":
        assert "actuator stiffness (N/m)" in ax.get_title()
    plt.close(fig)


def test_mode_shape_figure():
    from flapopt.fem.plate import modal_analysis
    from flapopt.model.wing import SemiEllipse
    from flapopt.plotting.modes import mode_shape_figure

    res = modal_analysis(SemiEllipse.from_mean_chord(51.9e-3, 18.26e-3), thickness=41e-6, density=1200.0,
                         youngs_modulus=1e9, poisson_ratio=0.0, n_modes=2, mesh_size=6e-3, element="argyris")
    strut = np.c_[np.zeros(5), np.linspace(0.0, 0.045, 5)]
    fig = mode_shape_figure(res, strut=strut)
    assert all_problems(fig) == []
    assert _legend_texts(fig.axes[0]) == ["strut"]
    labels = {a.get_ylabel() for a in fig.axes}
    assert "mode shape φ (1/√kg)" in labels and "spanwise y (mm)" in labels
    plt.close(fig)


@pytest.mark.parametrize("name, words", [
    ("params.actuator_stiffness_N_per_m", "actuator stiffness (N/m)"),
    ("outputs.power_rms_W", "power RMS (W)"),
    ("hinge_stiffness_Nm_per_rad", "hinge stiffness (N·m/rad)"),
    ("dq_sqrtkg_m_s", "dq (√kg·m/s)"),
    ("natural_frequency_hz", "natural frequency (Hz)"),
    ("strain_margin", "strain margin"),
    ("objective", "objective"),
    (r"$P_\mathrm{aero}$ (W)", r"$P_\mathrm{aero}$ (W)"),  # math text is left alone
])
def test_code_names_become_words_with_units(name, words):
    assert plotting.axis_label(name) == words
    assert "_" not in re.sub(r"\$[^$]*\$", "", plotting.axis_label(name))

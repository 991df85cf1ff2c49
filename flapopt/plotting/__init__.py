"""Every figure flapopt draws (matplotlib, Agg backend); nothing below this package plots.

:mod:`~flapopt.plotting.hover`
    Hover optimum figures (Fig. 5.4–5.6) and trajectories.
:mod:`~flapopt.plotting.batch`
    Plots of batch stores and trade results.
:mod:`~flapopt.plotting.modes`
    Mode shapes over the planform.
:mod:`~flapopt.plotting.studies`, :mod:`~flapopt.plotting.wing_design`
    Figures of the seed reproductions, the wing co-design and the scale study.

The helpers here are what every figure follows (``tests/test_figures.py`` checks them):

* :func:`axis_label` / :func:`label_axis`: words with units on the axes, never a code name
  (``actuator_stiffness_N_per_m`` -> "actuator stiffness (N/m)");
* :func:`legend_if_any`: a legend of the drawn series only — no entry for an all-NaN (or empty) series,
  no empty legend box; reference lines (:func:`reference_line`) carry a label and so appear in it;
* :func:`log_axis`: a log scale whose tick labels never overlap (minor labels off; 1-2-5 labels
  on an axis spanning less than a decade);
* :func:`stems`: a spectrum of harmonics as stems, not as a connected line;
* :func:`save_figure`: every figure written whole or not at all (:func:`flapopt.outputs.write_output`).
"""

from __future__ import annotations

import math
import pathlib
import re

__all__ = ["UNIT_SUFFIXES", "axis_label", "label_axis", "legend_if_any", "log_axis", "reference_line",
           "stems", "save_figure", "pyplot"]

UNIT_SUFFIXES = (
    ("_W_per_kg", "W/kg"), ("_N_per_m", "N/m"), ("_rad_per_m", "rad/m"), ("_Nm_per_rad", "N·m/rad"),
    ("_kg_m3", "kg/m³"), ("_sqrtkg_m_s", "√kg·m/s"), ("_sqrtkg_m", "√kg·m"), ("_m_s", "m/s"),
    ("_deg_s", "deg/s"), ("_hz", "Hz"), ("_Hz", "Hz"), ("_W", "W"), ("_N", "N"),
    ("_Nm", "N·m"), ("_deg", "deg"), ("_rad", "rad"), ("_kg", "kg"), ("_pa", "Pa"), ("_Pa", "Pa"),
    ("_mm", "mm"), ("_um", "µm"), ("_mg", "mg"), ("_ms", "ms"), ("_s", "s"), ("_m", "m"),
)
"""Name endings of flapopt's keys and the unit they stand for (longest first where one ends another)."""

_ACRONYMS = {"rms": "RMS", "nlp": "NLP", "fe": "FE", "dc": "DC", "le": "LE"}


def axis_label(name: str, unit: str | None = None) -> str:
    """Words with a unit for a key or code name: ``"outputs.actuator_stiffness_N_per_m"`` -> "actuator
    stiffness (N/m)".

    Parameters
    ----------
    name : str
        A key (``params.NAME``, ``outputs.NAME``, a bare ``NAME``) or any text; text without an
        underscore is returned as it is (with ``unit`` appended).
    unit : str, optional
        The unit, when the name does not end in one of :data:`UNIT_SUFFIXES`.

    Returns
    -------
    str
        ``"words (unit)"`` or ``"words"``.
    """
    text = str(name)
    group, dot, rest = text.partition(".")
    if dot and group in ("params", "outputs"):
        text = rest
    if "_" in text and "$" not in text:
        for suffix, u in UNIT_SUFFIXES:
            if text.endswith(suffix) and len(text) > len(suffix):
                text, unit = text[: -len(suffix)], unit or u
                break
        text = " ".join(_ACRONYMS.get(w.lower(), w) for w in text.split("_") if w)
    return f"{text} ({unit})" if unit else text


def label_axis(ax, x: str | None = None, y: str | None = None, *, x_unit: str | None = None,
               y_unit: str | None = None) -> None:
    """Set the axis labels of ``ax`` from names or words (:func:`axis_label`).

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    x, y : str, optional
        Key, code name or words of each axis; ``None`` leaves that label as it is.
    x_unit, y_unit : str, optional
        The unit, where the name does not end in one (:data:`UNIT_SUFFIXES`).
    """
    if x is not None:
        ax.set_xlabel(axis_label(x, x_unit))
    if y is not None:
        ax.set_ylabel(axis_label(y, y_unit))


def _drawn(artist) -> bool:
    """Whether ``artist`` shows any data: a line or collection with at least one finite point."""
    import numpy as np

    try:
        if hasattr(artist, "get_xydata"):
            xy = np.asarray(artist.get_xydata(), dtype=float)
        elif hasattr(artist, "get_offsets"):
            xy = np.asarray(artist.get_offsets(), dtype=float)
        elif hasattr(artist, "get_height") and hasattr(artist, "get_xy"):  # a bar
            xy = np.asarray([[artist.get_xy()[0], artist.get_height()]], dtype=float)
        else:
            return True
    except (TypeError, ValueError):
        return True
    if xy.size == 0:
        return False
    xy = xy.reshape(-1, xy.shape[-1]) if xy.ndim > 1 else xy.reshape(1, -1)
    return bool(np.any(np.all(np.isfinite(xy), axis=1)))


def legend_if_any(ax, **kwargs):
    """A legend of the series of ``ax`` that show data: entries of all-NaN or empty series are dropped,
    and no legend is drawn when nothing is left (an existing one is removed).

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    **kwargs
        Passed to ``ax.legend`` (``fontsize``, ``loc``, ...).

    Returns
    -------
    matplotlib.legend.Legend or None
    """
    handles, labels = ax.get_legend_handles_labels()
    keep = []
    for h, lab in zip(handles, labels, strict=True):
        parts = [c for c in getattr(h, "get_children", lambda: [])() if c is not None] if _is_container(h) else [h]
        if any(_drawn(p) for p in parts):
            keep.append((h, lab))
    if not keep:
        if ax.get_legend() is not None:
            ax.get_legend().remove()
        return None
    return ax.legend([h for h, _ in keep], [lab for _, lab in keep], **kwargs)


def _is_container(h) -> bool:
    from matplotlib.container import Container

    return isinstance(h, Container)


def reference_line(ax, value: float, label: str, *, axis: str = "x", **style):
    """A labelled reference line, so that it appears in the legend under ``label``.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    value : float
        Where the line is, in data units.
    label : str
        What it marks (words, with the value where it helps: "optimum ω₁/2π = 83.07 Hz").
    axis : {"x", "y"}
        ``"x"``: a vertical line at x = value (``axvline``); ``"y"``: a horizontal one (``axhline``).
    **style
        Line properties; default thin, dark grey, dotted.

    Returns
    -------
    matplotlib.lines.Line2D
    """
    style = {"color": "0.25", "lw": 0.8, "ls": ":", **style}
    line = ax.axvline if axis == "x" else ax.axhline
    return line(value, label=label, **style)


def log_axis(ax, which: str = "x") -> None:
    """Make ``which`` (``"x"``, ``"y"`` or ``"both"``) a log axis with readable tick labels.

    Call it after the data are drawn (the decision uses the axis limits). Minor tick labels are always
    off (minor ticks stay as marks). The labelled majors: the powers of ten on an axis spanning three
    decades or more; 1, 2 and 5 times them on one spanning one to three; at most five plain numbers on
    a shorter one — so labels never crowd or overlap.
    """
    from matplotlib.ticker import FuncFormatter, LogLocator, MaxNLocator, NullFormatter

    plain = FuncFormatter(lambda v, _pos: f"{v:g}")
    for name in ("x", "y") if which == "both" else (which,):
        getattr(ax, f"set_{name}scale")("log")
        axis = ax.xaxis if name == "x" else ax.yaxis
        lo, hi = sorted(getattr(ax, f"get_{name}lim")())
        decades = math.log10(hi / lo) if lo > 0 and hi > 0 else math.inf
        axis.set_minor_formatter(NullFormatter())
        if decades < 1.0:
            axis.set_major_locator(MaxNLocator(nbins=4, steps=[1, 2, 2.5, 5, 10]))
            axis.set_major_formatter(plain)
        elif decades < 3.0:
            axis.set_major_locator(LogLocator(base=10.0, subs=(1.0, 2.0, 5.0)))
            axis.set_major_formatter(plain)


def stems(ax, frequencies, amplitudes: dict, *, max_harmonics: int | None = None, spread: float = 0.25):
    """A spectrum as stems (never a line joining the harmonics), one labelled series per entry.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    frequencies : array_like
        The frequencies of the harmonics (evenly spaced, e.g. ``numpy.fft.rfftfreq``).
    amplitudes : dict
        label -> amplitudes at ``frequencies``.
    max_harmonics : int, optional
        Draw only the first this many frequencies.
    spread : float
        The series sit side by side around each frequency, over this fraction of the spacing.

    Returns
    -------
    list of matplotlib.container.StemContainer
        One per series.
    """
    import numpy as np

    f = np.asarray(frequencies, dtype=float)[:max_harmonics]
    step = float(np.min(np.diff(f))) if len(f) > 1 else 1.0
    n = max(len(amplitudes), 1)
    out = []
    for i, (label, a) in enumerate(amplitudes.items()):
        dx = spread * step * ((i - (n - 1) / 2) / max(n - 1, 1)) if n > 1 else 0.0
        c = ax.stem(f + dx, np.asarray(a, dtype=float)[: len(f)], linefmt=f"C{i}-", markerfmt=f"C{i}o",
                    basefmt=" ", label=label)
        c.markerline.set_markersize(4)
        out.append(c)
    return out


def pyplot():
    """matplotlib's pyplot on the Agg backend (no display needed).

    Returns
    -------
    module
        ``matplotlib.pyplot``.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


_SUFFIX_FORMAT = re.compile(r"^\.([A-Za-z0-9]+)$")


def save_figure(fig, path, *, dpi: int = 120, option: str = "--out", close: bool = True) -> str:
    """Write ``fig`` to ``path`` whole or not at all (:func:`flapopt.outputs.write_output`: a temporary
    file in the same folder, renamed onto it; a device or FIFO written through).

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    path : str or os.PathLike
        The format is the path's suffix (``.png`` when it has none).
    dpi : int
    option : str
        The option that named the folder, for the error messages.
    close : bool
        Close the figure afterwards.

    Returns
    -------
    str
        ``path``.
    """
    from flapopt.outputs import write_output

    m = _SUFFIX_FORMAT.match(pathlib.Path(path).suffix)
    fmt = m.group(1).lower() if m else "png"
    try:
        write_output(option, path, lambda target: fig.savefig(target, dpi=dpi, format=fmt))
    finally:
        if close:
            pyplot().close(fig)
    return str(path)

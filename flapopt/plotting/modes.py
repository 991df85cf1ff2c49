"""Mode-shape figures: φ_k over the planform with nodal lines (``flapopt modes``, ``flapopt wing show``).

The callers write the figure (:func:`flapopt.cli._script.write_png`, whole or not at all).
"""

from __future__ import annotations

import math

import numpy as np


def mode_shape_figure(res, *, strut=None, point_masses=(), title: str | None = None, mesh: bool = False):
    """A matplotlib figure of the modes of ``res`` (a plate FE result: points, triangles, nodal_shape, …).

    Parameters
    ----------
    res : PlateModes or WingModes
        ``points`` (m), ``triangles``, ``nodal_shape`` (nodes, n), ``natural_frequency_hz``, ``labels``.
    strut : (M, 2) array, optional
        The strut's curve (m), drawn on every mode.
    point_masses : iterable
        Objects with ``x``, ``y`` (m), drawn as triangles.
    title : str, optional
    mesh : bool
        Draw the triangulation.
    """
    from matplotlib.tri import Triangulation

    from flapopt.plotting import label_axis, legend_if_any, pyplot

    plt = pyplot()

    n = res.n_modes
    cols = min(n, 4)
    rows = int(math.ceil(n / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(3.2 * cols, 3.7 * rows), squeeze=False)
    tri = Triangulation(res.points[:, 0] * 1e3, res.points[:, 1] * 1e3, res.triangles)
    for k, ax in enumerate(axes.ravel()):
        if k >= n:
            ax.axis("off")
            continue
        phi = res.nodal_shape[:, k]
        lim = float(np.max(np.abs(phi)))
        cs = ax.tricontourf(tri, phi, levels=21, cmap="RdBu_r", vmin=-lim, vmax=lim)
        ax.tricontour(tri, phi, levels=[0.0], colors="k", linewidths=0.8)
        if mesh:
            ax.triplot(tri, color="0.6", linewidth=0.2)
        if strut is not None:
            ax.plot(strut[:, 0] * 1e3, strut[:, 1] * 1e3, color="0.15", linewidth=2.5,
                    label="strut" if k == 0 else "_strut")  # one legend, on the first panel
        for p in point_masses:
            ax.plot(p.x * 1e3, p.y * 1e3, "k^", markersize=5)
        ax.set_aspect("equal")
        ax.set_title(f"mode {k + 1}: {res.natural_frequency_hz[k]:.4g} Hz\n{res.labels[k]}", fontsize=9)
        label_axis(ax, "chordwise x", "spanwise y", x_unit="mm", y_unit="mm")
        fig.colorbar(cs, ax=ax, shrink=0.7, label="mode shape φ (1/√kg)")
    if strut is not None or point_masses:
        if point_masses:
            axes.ravel()[0].plot([], [], "k^", markersize=5, label="point masses")
        legend_if_any(axes.ravel()[0], fontsize=7, loc="lower right")
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return fig

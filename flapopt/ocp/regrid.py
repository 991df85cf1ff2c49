"""Multipliers of one collocation grid carried to another: the dual half of a coarse-to-fine start.

A solution of an :class:`~flapopt.ocp.OCP` on one grid is sampled by name onto another grid for the
primal start (:meth:`~flapopt.ocp.Solution.as_guess`). Its multipliers are functions of time too,
but each kind of row (:class:`flapopt.ocp.layout.Rows`) carries its own grid factor. With
h = T/N, quadrature weights w_j and normalised time τ = (t − t₀)/T:

* collocation defects are written per horizon (``N ·`` the interval residual ≈ T(ẋ − f)), so
  ∑ λ_kj · T r(t_kj) ≈ ∫ p r dt gives λ_kj ≈ w_j p(τ_kj) / N: the *density* λ N / w_j is
  carried, and the new grid's multiplier is density · w'_j / N';
* path constraints at the collocation points and bounds of the collocation states and controls
  are quadrature-weighted the same way (λ ≈ h w_j μ): density λ N / w_j;
* integral accumulator rows (``N ·`` the interval increment) and bounds of the node states:
  density λ N;
* continuity rows and statics links: O(1) (the costate at the interval end, the sensitivity
  accumulated along the links), interpolated as they are;
* boundary, integral and variable (point) rows, end-point path rows, bounds of the statics and
  of a₀ = 0: the same rows on every grid, copied.

Densities are interpolated linearly in τ (periodically for periodic problems). The grids may
differ in N, scheme and grid offset. The result is a start, not an answer: how close it is
depends on how well the coarse grid resolves the solution (``docs/transcription.md``).
"""

from __future__ import annotations

import numpy as np

from flapopt.errors import InputError


def _times(nlp, where: str) -> np.ndarray:
    """Normalised times of a grid: ``"points"`` (N d collocation points, interval-major), ``"nodes"``
    (N + 1 interval ends), ``"mid"`` (N interval mid-points)."""
    N, off = nlp.N, nlp.grid_offset
    if where == "points":
        return ((np.arange(N)[:, None] + off + np.asarray(nlp.scheme.points)[None, :]) / N).ravel()
    if where == "nodes":
        return (np.arange(N + 1) + off) / N
    return (np.arange(N) + off + 0.5) / N


def _interp(nlp, t_from, vals, t_to, *, wrap: bool = True) -> np.ndarray:
    """Rows of ``vals`` (m, len(t_from)) at ``t_to``: (m, len(t_to)); periodically for periodic problems
    unless ``wrap`` is False (the statics links and accumulators run from t₀ to t_f either way)."""
    vals = np.atleast_2d(vals)
    if vals.shape[0] == 0 or t_to.size == 0:
        return np.zeros((vals.shape[0], t_to.size))
    if t_from.size == 1:
        return np.repeat(vals, t_to.size, axis=1)
    period = 1.0 if (nlp.periodic and wrap) else None
    return np.stack([np.interp(t_to, t_from, v, period=period) for v in vals])


def transfer_multipliers(nlp, sol) -> tuple[np.ndarray, np.ndarray]:
    """(lam_x, lam_g) for ``nlp`` from ``sol``, a solution of the same OCP on another grid.

    Parameters
    ----------
    nlp : Collocation
        The grid the multipliers are for.
    sol : Solution
        Converged or not, with finite multipliers, of a :class:`Collocation` of ``nlp.ocp``.

    Returns
    -------
    lam_x : (nlp.nw,) array
    lam_g : (nlp.ng,) array
        In the NLP's scaled units and CasADi's sign convention, like ``Solution.lam_x``/``lam_g``.
    """
    src = sol.nlp
    if src is None or src.ocp is not nlp.ocp:
        raise InputError("multipliers can only be carried between grids of the same OCP")
    if sol.lam_g is None or not (np.all(np.isfinite(sol.lam_g)) and np.all(np.isfinite(sol.lam_x))):
        raise InputError("the solution has no finite multipliers to carry over")
    lam_x, lam_g = np.zeros(nlp.nw), np.zeros(nlp.ng)
    Ns, Nt = src.N, nlp.N
    ds, dt = src.scheme.degree, nlp.scheme.degree
    ws, wt = np.asarray(src.scheme.weights, float), np.asarray(nlp.scheme.weights, float)
    nx, nA = nlp.nx, nlp.nA
    Rs, Rt = src.layout.rows, nlp.layout.rows
    npath = Rt.npath
    tps, tpt = _times(src, "points"), _times(nlp, "points")
    tns, tnt = _times(src, "nodes"), _times(nlp, "nodes")
    ls = sol.lam_g

    def pointwise(vals_s, n):  # (Ns, ds, n) multipliers at collocation points -> (Nt, dt, n)
        dens = vals_s * Ns / ws[None, :, None]
        dens = dens.transpose(2, 0, 1).reshape(n, Ns * ds)
        out = _interp(nlp, tps, dens, tpt).reshape(n, Nt, dt).transpose(1, 2, 0)
        return out * wt[None, :, None] / Nt

    # rows("defects") and rows("path") are (rows per interval, N), point-major within an interval
    lam_g[Rt.rows("defects")] = pointwise(ls[Rs.rows("defects")].T.reshape(Ns, ds, nx), nx).reshape(Nt, nx * dt).T
    lam_g[Rt.rows("continuity")] = _interp(nlp, tns[1:], ls[Rs.rows("continuity")], tnt[1:])
    if nA:
        acc = ls[Rs.rows("accumulators")] * Ns
        lam_g[Rt.rows("accumulators")] = _interp(nlp, _times(src, "mid"), acc, _times(nlp, "mid"), wrap=False) / Nt
    if npath:
        ps = ls[Rs.rows("path")].T.reshape(Ns, ds, npath)
        lam_g[Rt.rows("path")] = pointwise(ps, npath).reshape(Nt, dt * npath).T
    if Rt.n_links and Rs.n_links:
        lam_g[Rt.rows("links")] = _interp(nlp, tns[1:-1], ls[Rs.rows("links")], tnt[1:-1], wrap=False)
    if Rs.end_signature() == Rt.end_signature():  # the same end-point rows (path, control bounds at t0/tf)
        lam_g[Rt.rows("ends")] = ls[Rs.rows("ends")]
    lam_g[Rt.rows("points")] = ls[Rs.rows("points")]  # point rows: the same on every grid
    lx, ix_s, ix_t = sol.lam_x, src.idx, nlp.idx
    lam_x[ix_t["xk"]] = _interp(nlp, tns, lx[ix_s["xk"]], tnt) * Ns / Nt
    for key, n in (("X", nx), ("U", nlp.nu)):
        if n:
            vals = lx[ix_s[key]].reshape(n, Ns, ds).transpose(1, 2, 0)
            lam_x[ix_t[key]] = pointwise(vals, n).transpose(2, 0, 1).reshape(n, Nt * dt)
    if nlp.nv:
        lam_x[ix_t["v"][:, 0]] = lx[ix_s["v"][:, 0]]
    if nA:  # only a₀ = 0 is bounded; its multiplier is the integral row's (N · λ_acc ≈ ν): O(1)
        lam_x[ix_t["a"][:, 0]] = lx[ix_s["a"][:, 0]]
    return lam_x, lam_g

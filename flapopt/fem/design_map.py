"""Modal data as smooth functions of the structural design variables (a CasADi Function).

:func:`build_design_map` turns a wing definition and a box of structural design variables
(membrane thickness, E and ρ; strut size, E, G and ρ) into a :class:`DesignMap` whose
:attr:`~DesignMap.function` is a CasADi Function from the variables (SI) to what the modal wing
model uses: ω_k, a_k, b_k (Eq. 2.11–2.12), wing mass and inertia (Eq. 4.8), and the peak modal
strains of membrane and strut (Eq. 2.26–2.28) for strain-limit constraints.

Method
------
1. **Exact scaling laws.** The FE model of :mod:`flapopt.fem.wing_modes` is affine in the
   rigidities (module notes there): ω_k² = D/(σR⁴) λ̂_k(p), a_k = √σ R² â_k(p), strains ∝
   (t or strut depth)/(2R³√σ), with D = E t³/(12(1 − ν²)), σ = ρt and only the dimensionless
   ratios p = (κ_b = EI/(DR), κ_t/κ_b = GJ/EI, μ = m'/(σR), μ_p = 1/(σR²)) left. Mass and
   inertia are exactly σ·(membrane moments) + m'·(strut moments) + point masses. So ω ∝ √(E/ρ) t
   and mass ∝ ρt hold exactly for the membrane-only wing, and only λ̂, â and the scaled strain
   peaks need a model — of at most four variables, whatever the number of design variables.
2. **Reduced basis.** Eigenvectors at the corners, centre and face centres of the box in p
   (log scale) span a basis V; the FE eigenproblem projected on V (Rayleigh–Ritz, upper bounds
   on λ) is checked against full FE solves at random points and enriched there until ω agrees to
   ``rb_tol``.
3. **Chebyshev interpolation in log p.** log λ̂_k, â_k and the log strain peaks are interpolated
   on tensor Chebyshev–Lobatto grids in u = log p (degrees doubled per variable until random
   held-out points agree to ``fit_tol``), with mode signs made continuous by marching through the
   grid from the centre (eigenvectors have no sign; the dynamics are invariant under φ → −φ).
   The interpolant is a polynomial in u: smooth, with exact derivatives in CasADi.

Modes are the lowest ``n_modes`` by frequency. Where two of them approach (veering), the
polynomial needs high degree; the build stops at ``max_nodes`` and reports the errors it
reached (:attr:`DesignMap.report`). The map is valid inside the box only: bound the design
variables by :attr:`DesignMap.bounds` in an optimisation.

Error model: error vs the FE on the same mesh = Rayleigh–Ritz error (measured against full FE
solves at the build's check points) + interpolation error (measured at random held-out points);
both are in :attr:`DesignMap.report`. The FE discretisation error itself (mesh) is separate
(``docs/wings.md`` shows its convergence).
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import math
import pathlib
from collections import deque

import casadi as ca
import numpy as np
import scipy.linalg
import scipy.sparse

from flapopt.cache import cache_root
from flapopt.errors import InputError
from flapopt.fem.wing_modes import (
    CACHE_VERSION,
    check_mesh_size,
    principal_strain_magnitude,
    scales,
    wing_fe,
)
from flapopt.model.wing_definition import WingDefinition, check_thin_membrane, definition_to_dict, section_properties

MEMBRANE_VARIABLES = ("membrane_thickness", "membrane_youngs_modulus", "membrane_density")
SECTION_VARIABLES = {"circular": ("strut_diameter",), "tube": ("strut_diameter", "strut_wall"),
                     "rectangular": ("strut_width", "strut_thickness")}
STRUT_MATERIAL_VARIABLES = ("strut_youngs_modulus", "strut_shear_modulus", "strut_density")
STRUT_ATTRIBUTES = {"strut_diameter": "diameter", "strut_wall": "wall", "strut_width": "width",
                    "strut_thickness": "thickness"}
"""The :class:`~flapopt.model.wing_definition.Strut` field each section variable sets."""
SIZE_VARIABLES = ("membrane_thickness", *STRUT_ATTRIBUTES)
"""The variables that size the structure; the others (moduli, densities) change a material."""
UNITS = {"membrane_thickness": "m", "membrane_youngs_modulus": "Pa", "membrane_density": "kg/m^3",
         "strut_diameter": "m", "strut_wall": "m", "strut_width": "m", "strut_thickness": "m",
         "strut_youngs_modulus": "Pa", "strut_shear_modulus": "Pa", "strut_density": "kg/m^3"}
OUTPUTS = ("omega", "a", "b", "mass", "inertia", "membrane_strain", "strut_strain")
DEFLECTION_OUTPUT = "deflection"
"""The peak-deflection output (:attr:`DesignMap.deflection_function`): max over the FE vertices of |φ_k| (m per unit
modal amplitude q_k, i.e. 1/√kg), the modes' largest deflection (for most wings at the trailing-edge tip)."""
MAP_LAYOUT = 2
"""Version of the map's content (2: with the peak deflection per mode); part of the cache key."""
_RATIOS = ("kb", "ktr", "mu", "mup")


def design_variables(defn: WingDefinition) -> dict[str, float]:
    """The structural design variables of a definition and their values (SI), in map order."""
    mem = defn.membrane
    out = dict(zip(MEMBRANE_VARIABLES, (mem.thickness, mem.material.youngs_modulus, mem.material.density),
                   strict=True))
    st = defn.strut
    if st is not None:
        for name in SECTION_VARIABLES[st.section]:
            out[name] = getattr(st, STRUT_ATTRIBUTES[name])
        out.update(zip(STRUT_MATERIAL_VARIABLES, (st.material.youngs_modulus, st.material.shear_modulus,
                                                  st.material.density), strict=True))
    return out


def check_design_variables(defn: WingDefinition, names, *, sizes_only: bool = False,
                           where: str = "") -> dict[str, float]:
    """:func:`design_variables` of ``defn``, after checking that every name in ``names`` is one of them.

    The one check of design-variable names, for the map (its box and values) and the layers
    above it (the co-design's structure sources), so that a name is refused alike everywhere.

    Parameters
    ----------
    defn : WingDefinition
    names : iterable of str
        The names given (a dict's keys count).
    sizes_only : bool
        Refuse the variables that change a material (only :data:`SIZE_VARIABLES` may change, as
        when the materials are kept by name).
    where : str
        What the names belong to, prefixed to the message (e.g. ``"design box"``).

    Raises
    ------
    flapopt.errors.InputError
        A name that is not a design variable of this wing (the message lists the wing's), or with
        ``sizes_only`` one that changes a material.
    """
    cur = design_variables(defn)
    names = set(names)
    head = f"{where}: " if where else ""
    unknown = sorted(names - set(cur))
    if unknown:
        kind = "variable" if where else "design variable"
        raise InputError(f"{head}unknown {kind}{'s' if len(unknown) > 1 else ''} "
                         f"{', '.join(map(repr, unknown))}; this wing has {', '.join(cur)}")
    other = sorted(names - set(SIZE_VARIABLES)) if sizes_only else []
    if other:
        raise InputError(f"{head}design variable(s) {', '.join(map(repr, other))} change a material; the materials "
                         f"are kept here (by name), only {', '.join(k for k in SIZE_VARIABLES if k in cur)} vary")
    return cur


def definition_at(defn: WingDefinition, values: dict) -> WingDefinition:
    """The definition with design variables replaced (SI; names of :func:`design_variables`).

    Changed moduli or densities make new materials (named ``"… (design)"``); see
    :func:`sized_definition` to keep the materials by name.
    """
    cur = check_design_variables(defn, values)
    v = {**cur, **{k: float(x) for k, x in values.items()}}
    mm = dataclasses.replace(defn.membrane.material, youngs_modulus=v["membrane_youngs_modulus"],
                             density=v["membrane_density"], name=defn.membrane.material.name + " (design)",
                             shear_modulus=None)
    new = defn.with_structure(membrane_thickness=v["membrane_thickness"], membrane_material=mm)
    st = defn.strut
    if st is not None:
        sm = dataclasses.replace(st.material, youngs_modulus=v["strut_youngs_modulus"],
                                 shear_modulus=v["strut_shear_modulus"], density=v["strut_density"],
                                 name=st.material.name + " (design)")
        new = new.with_structure(material=sm, **{STRUT_ATTRIBUTES[k]: v[k] for k in SECTION_VARIABLES[st.section]})
    return new


def sized_definition(defn: WingDefinition, values: dict) -> WingDefinition:
    """The definition with membrane thickness and strut section changed (SI; :data:`SIZE_VARIABLES`),
    the materials kept by name, so that a written file names its rows of the materials table.

    A variable that changes a material is refused (:func:`check_design_variables` with ``sizes_only``).
    """
    check_design_variables(defn, values, sizes_only=True)
    strut = {STRUT_ATTRIBUTES[k]: float(v) for k, v in values.items() if k in STRUT_ATTRIBUTES}
    t = values.get("membrane_thickness")
    return defn.with_structure(membrane_thickness=None if t is None else float(t), **strut)


@dataclasses.dataclass(frozen=True)
class DesignBox:
    """Bounds (lo, hi) in SI of the structural design variables; the others stay at the
    definition's values.

    Parameters
    ----------
    bounds : dict
        name → (lo, hi), names from :func:`design_variables` (e.g. ``"strut_diameter"``).
    """

    bounds: dict

    @classmethod
    def around(cls, defn: WingDefinition, factor: float = 2.0, only=None) -> DesignBox:
        """Each variable (or those in ``only``) in [v/factor, v·factor] around the definition's value."""
        if not factor >= 1.0:
            raise InputError(f"factor must be >= 1, got {factor!r}")
        cur = check_design_variables(defn, only or (), where="design box")
        names = cur if only is None else only
        return cls({k: (cur[k] / factor, cur[k] * factor) for k in names})

    def full(self, defn: WingDefinition) -> dict[str, tuple[float, float]]:
        """Every variable's (lo, hi), fixed ones as (v, v); validated against the definition."""
        cur = check_design_variables(defn, self.bounds, where="design box")
        out = {k: (v, v) for k, v in cur.items()}
        for k, b in self.bounds.items():
            try:
                lo, hi = (float(b[0]), float(b[1]))
            except (TypeError, ValueError, IndexError):
                raise InputError(f"design box: {k} must be (lo, hi) in {UNITS[k]}, got {b!r}") from None
            if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo <= hi):
                raise InputError(f"design box: {k} needs finite 0 < lo <= hi ({UNITS[k]}), got ({lo!r}, {hi!r})")
            out[k] = (lo, hi)
        if "membrane_thickness" in self.bounds:  # the thin-plate limit holds over the whole box
            check_thin_membrane(defn, "design box: membrane_thickness upper bound",
                                thickness=out["membrane_thickness"][1])
        return out


def _ratios(defn: WingDefinition, v: dict) -> dict:
    """Rigidities and the ratios p from design values (floats or CasADi symbols)."""
    L = defn.planform.span
    nu = defn.membrane.material.poisson_ratio
    t, E, rho = v["membrane_thickness"], v["membrane_youngs_modulus"], v["membrane_density"]
    D = E * t**3 / (12.0 * (1.0 - nu * nu))
    sig = rho * t
    out = {"D": D, "sigma": sig, "m_line": 0.0 * sig, "depth": 0.0 * sig, "kb": None, "ktr": None, "mu": None,
           "mup": 1.0 / (sig * L * L)}
    st = defn.strut
    if st is not None:
        sec = section_properties(st.section, diameter=v.get("strut_diameter"), wall=v.get("strut_wall"),
                                 width=v.get("strut_width"), thickness=v.get("strut_thickness"))
        EI, GJ = v["strut_youngs_modulus"] * sec["I"], v["strut_shear_modulus"] * sec["J"]
        m_line = v["strut_density"] * sec["A"]
        out.update(m_line=m_line, depth=sec["depth"], kb=EI / (D * L), ktr=GJ / EI, mu=m_line / (sig * L))
    return out


def _polynomial(coef: np.ndarray, degrees, fit_tol: float, name: str, *, inline: bool = False) -> ca.Function:
    """The tensor Chebyshev series y(ξ) = Σ_i C_i T_i1(ξ_1)···T_iD(ξ_D) as a Function of ξ (D) → y (outputs).

    ``coef`` has shape (p_1 + 1, …, p_D + 1, outputs). Coefficients below 1e-4 · ``fit_tol`` of an
    output's largest cannot matter at the fit tolerance and are dropped.

    The default is a compact Function called, never inlined, from the SX graphs that use it (an SX call
    node): the first contraction is one sparse matrix-vector product in compiled code, and CasADi's
    derivatives of it are products with the same matrix, where an inlined series costs one SX
    instruction per term and output (about 10⁵ for a degree-(128, 32) map, 6·10⁵ for its Hessian), in
    every function and derivative of the NLP that contains it. ``inline=True`` gives that inlined SX
    Function (the same polynomial, summed in another order). SX call nodes are new in CasADi (3.8.2 here;
    3.6.5 has none and inlines the compact Function when SX calls it: the old speed, the same values).
    """
    D, n_out = len(degrees), coef.shape[-1]
    C = np.moveaxis(coef.reshape(*[p + 1 for p in degrees], n_out), -1, 0)  # (outputs, p_1 + 1, ..., p_D + 1)
    flat = C.reshape(n_out, -1)
    keep = np.abs(flat) > 1e-4 * fit_tol * np.max(np.abs(flat), axis=1, keepdims=True)
    C = np.where(keep, flat, 0.0).reshape(C.shape)
    xs = ca.SX.sym("xi", D)
    T = []
    for d, p in enumerate(degrees):
        t = [ca.SX.ones(1), xs[d]]
        for _ in range(2, p + 1):
            t.append(2 * xs[d] * t[-1] - t[-2])
        T.append(ca.vertcat(*t[: p + 1]))
    if inline or D == 0:  # no coordinate: a constant
        basis = ca.SX.ones(1)
        for t in T:
            basis = ca.kron(basis, t)
        return ca.Function(name, [xs], [ca.mtimes(ca.DM(scipy.sparse.csc_matrix(C.reshape(n_out, -1))), basis)])
    cheb = ca.Function(f"{name}_basis", [xs], T)
    xm = ca.MX.sym("xi", D)
    Tm = cheb(xm)
    # contract the last coordinate first: C's row-major layout has it fastest
    v = ca.mtimes(ca.DM(scipy.sparse.csc_matrix(C.reshape(-1, degrees[-1] + 1))), Tm[-1])
    for d in reversed(range(D - 1)):
        v = ca.mtimes(ca.reshape(v, degrees[d] + 1, v.numel() // (degrees[d] + 1)).T, Tm[d])
    return ca.Function(name, [xm], [v], {"never_inline": True})


def _cheb_nodes(p: int) -> np.ndarray:
    return np.array([0.0]) if p == 0 else -np.cos(np.pi * np.arange(p + 1) / p)


# ---------------------------------------------------------------------------------------------
# Sampling: reduced basis over the box
# ---------------------------------------------------------------------------------------------
class _Sampler:
    """λ̂, â, scaled strain peaks at ratio points, by full FE or the reduced basis."""

    def __init__(self, defn: WingDefinition, fe, n_modes: int, fixed: dict):
        self.defn, self.fe, self.n = defn, fe, n_modes
        self.fixed = fixed  # ratio values of the inactive coordinates
        self.V = None
        self.has_strut = defn.strut is not None

    def ratios(self, p: dict) -> tuple[float, float, float, float]:
        q = {**self.fixed, **p}
        kb = q["kb"] if self.has_strut else 0.0
        return kb, (kb * q["ktr"] if self.has_strut else 0.0), (q["mu"] if self.has_strut else 0.0), q["mup"]

    def full(self, p: dict, n_extra: int = 0):
        kb, kt, mu, mup = self.ratios(p)
        lam, V = self.fe.solve(kb, kt, mu, mup, self.n + n_extra)
        return lam, V

    def set_basis(self, snapshots: np.ndarray) -> None:
        Q, s, _ = np.linalg.svd(snapshots, full_matrices=False)
        Q = Q[:, s > 1e-10 * s[0]]
        self.V = Q
        TV = self.fe.T @ Q
        self.Kr = {k: TV.T @ (self.fe.K[k] @ TV) for k in ("p", "b", "t")}
        self.Mr = {k: TV.T @ (self.fe.M[k] @ TV) for k in ("p", "b", "pt")}

    def reduced(self, p: dict):
        kb, kt, mu, mup = self.ratios(p)
        K = self.Kr["p"] + kb * self.Kr["b"] + kt * self.Kr["t"]
        M = self.Mr["p"] + mu * self.Mr["b"] + mup * self.Mr["pt"]
        lam, Y = scipy.linalg.eigh(K, M, subset_by_index=[0, self.n - 1])
        return lam, Y, M

    def outputs(self, lam: np.ndarray, V: np.ndarray, p: dict) -> np.ndarray:
        """Row [log λ̂ (n), â (n·2), log ê (n), log ŝ (n), log d̂ (n)] from reduced-space vectors V (n_free, n);
        d̂_k = max over the vertices of |φ̂_k| (scaled deflection, φ_k = φ̂_k / (√σ R))."""
        fe = self.fe
        _, _, mu, mup = self.ratios(p)
        U = fe.T @ V
        ahat = ((fe.f["p"] + mu * fe.f["b"] + mup * fe.f["pt"]) @ U).T  # (n, 2)
        H = fe.hessian_nodes(U)
        shape = fe.membrane_shape_nodes
        eps = shape[None, :, None] * np.stack([H[..., 0], H[..., 1], 2.0 * H[..., 2]], axis=-1)
        e_peak = principal_strain_magnitude(eps[:, fe.strain_nodes]).max(axis=1)
        s_peak = np.ones(self.n)
        if fe.strut_nodes.size:
            t = fe.strut_tangent
            Hs = H[:, fe.strut_nodes, :]
            wss = Hs[..., 0] * t[:, 0] ** 2 + 2 * Hs[..., 2] * t[:, 0] * t[:, 1] + Hs[..., 1] * t[:, 1] ** 2
            s_peak = np.max(fe.strut_factor_nodes * np.abs(wss), axis=1)
        d_peak = np.max(np.abs(U[fe.nodal_dofs[0]]), axis=0)
        return np.r_[np.log(lam), ahat.ravel(), np.log(e_peak), np.log(s_peak), np.log(d_peak)]


# ---------------------------------------------------------------------------------------------
# The map
# ---------------------------------------------------------------------------------------------
@dataclasses.dataclass
class DesignMap:
    """Modal data of a wing as a CasADi Function of its structural design variables.

    Attributes
    ----------
    function : casadi.Function
        Inputs: the scalar design variables :attr:`variables` (SI, see :data:`UNITS`).
        Outputs (SI):

        * ``omega`` (n): ω_k (rad/s), the lowest n modes in ascending order;
        * ``a`` (2n): (a_1x, a_1y, a_2x, …) of Eq. 2.11 (√kg·m) — the layout of
          :func:`flapopt.model.structure.modal_functions`' ``a`` input;
        * ``b`` (2n): b_k = a_k rotated by +90° (Eq. 2.12);
        * ``mass`` (1): wing mass (kg);
        * ``inertia`` (4): (I_xx, I_yy, I_xy, I_zz) about the root (kg·m², Eq. 4.8) — the layout
          of the model's ``inertia`` input;
        * ``membrane_strain`` (n): peak principal surface strain of the membrane per unit
          modal amplitude, max(|ε₁|, |ε₂|) (1/(√kg·m)); multiply by |q_k| for the strain;
        * ``strut_strain`` (n): peak axial surface strain of the strut, (depth/2)|w,ss|, per unit
          q_k (1/(√kg·m)); zeros without a strut.
    deflection_function : casadi.Function or None
        Same inputs; output ``deflection`` (n): the peak deflection per unit modal amplitude,
        max over the FE vertices of |φ_k| (m/(√kg·m) = 1/√kg). Σ_k |q_k| · deflection_k bounds the wing's
        peak deflection (exact for one mode, or where the modes peak at the same point; the modes of
        a wing usually do, at the trailing-edge tip). None for a map saved before it existed.
    variables : tuple of str
    bounds : dict
        name → (lo, hi) (SI): the box the map is valid in.
    defaults : dict
        The definition's values.
    labels : tuple of str
        Classification of the n modes at the box centre (FE).
    report : dict
        Build diagnostics: degrees, nodes, Rayleigh–Ritz and interpolation errors.
    """

    definition: WingDefinition
    n_modes: int
    bounds: dict
    coordinates: tuple
    lo: np.ndarray
    hi: np.ndarray
    fixed: dict
    degrees: tuple
    coefficients: np.ndarray
    moments: dict
    labels: tuple
    report: dict
    mesh_size: float
    deflection_coefficients: np.ndarray | None = None
    function: ca.Function = dataclasses.field(init=False, repr=False)
    deflection_function: ca.Function | None = dataclasses.field(init=False, repr=False)

    def __post_init__(self):
        self.function, self.deflection_function = self._build_functions()

    @property
    def variables(self) -> tuple[str, ...]:
        return tuple(design_variables(self.definition))

    @property
    def defaults(self) -> dict[str, float]:
        return design_variables(self.definition)

    def _build_functions(self, *, inline: bool = False) -> tuple[ca.Function, ca.Function | None]:
        """(:attr:`function`, :attr:`deflection_function`); ``inline=True`` writes the polynomials into the SX
        graph term by term (the reference the compact call is tested against, see :func:`_polynomial`)."""
        defn, n = self.definition, self.n_modes
        L = defn.planform.span
        syms = {k: ca.SX.sym(k) for k in self.variables}
        r = _ratios(defn, syms)
        xi = [2.0 * (ca.log(r[name]) - lo) / (hi - lo) - 1.0
              for name, lo, hi in zip(self.coordinates, self.lo, self.hi, strict=True)]
        fit_tol = self.report.get("fit_tol", 1e-3)

        def poly(coef, name):
            return _polynomial(coef, self.degrees, fit_tol, name, inline=inline)(ca.vertcat(*xi))

        y = poly(self.coefficients, "wing_design_map_polynomial")
        loglam, ahat = y[0:n], ca.reshape(y[n:3 * n], 2, n).T
        le, ls = y[3 * n:4 * n], y[4 * n:5 * n]
        D, sig, m_line = r["D"], r["sigma"], r["m_line"]
        omega = ca.sqrt(D / (sig * L**4)) * ca.exp(0.5 * loglam)
        a = ca.sqrt(sig) * L * L * ahat
        b = ca.horzcat(-a[:, 1], a[:, 0])
        mo = self.moments
        tot = [sig * mo["p"][k] + m_line * mo["b"][k] + mo["pt"][k] for k in range(4)]
        inertia = ca.vertcat(tot[2], tot[1], tot[3], tot[2] + tot[1])
        fac = 1.0 / (2.0 * L**3 * ca.sqrt(sig))
        eps_m = fac * syms["membrane_thickness"] * ca.exp(le)
        eps_s = fac * r["depth"] * ca.exp(ls) if defn.strut is not None else ca.SX.zeros(n)
        outs = [omega, ca.reshape(a.T, 2 * n, 1), ca.reshape(b.T, 2 * n, 1), tot[0], inertia, eps_m, eps_s]
        deflection = None
        if self.deflection_coefficients is not None:
            w_peak = ca.exp(poly(self.deflection_coefficients, "wing_design_map_deflection_polynomial")) \
                / (ca.sqrt(sig) * L)
            deflection = ca.Function("wing_design_map_deflection", [syms[k] for k in self.variables], [w_peak],
                                     list(self.variables), [DEFLECTION_OUTPUT])
        return ca.Function("wing_design_map", [syms[k] for k in self.variables], outs, list(self.variables),
                           list(OUTPUTS)), deflection

    def evaluate(self, **values) -> dict[str, np.ndarray]:
        """Numeric outputs at design values (SI; missing variables take the definition's values)."""
        cur = check_design_variables(self.definition, values)
        v = {**cur, **values}
        for k, (lo, hi) in self.bounds.items():
            if not lo * (1 - 1e-9) <= v[k] <= hi * (1 + 1e-9):
                raise InputError(f"{k} = {v[k]!r} {UNITS[k]} is outside the map's box [{lo:g}, {hi:g}]")
        args = {k: v[k] for k in self.variables}
        res = self.function(**args)
        out = {k: np.asarray(res[k], dtype=float).ravel() for k in OUTPUTS}
        if self.deflection_function is not None:
            out[DEFLECTION_OUTPUT] = np.asarray(self.deflection_function(**args)[DEFLECTION_OUTPUT], float).ravel()
        return out

    def definition_at(self, **values) -> WingDefinition:
        """The wing definition at these design values (for direct FE checks)."""
        return definition_at(self.definition, values)

    # -- persistence --------------------------------------------------------------------
    def save(self, path) -> pathlib.Path:
        """Write the map (coefficients and metadata) to an ``.npz`` file."""
        meta = {"definition": definition_to_dict(self.definition), "n_modes": self.n_modes,
                "bounds": self.bounds, "coordinates": list(self.coordinates), "fixed": self.fixed,
                "degrees": list(self.degrees), "labels": list(self.labels), "report": self.report,
                "mesh_size": self.mesh_size, "moments": {k: list(map(float, v)) for k, v in self.moments.items()},
                "version": CACHE_VERSION}
        p = pathlib.Path(path)
        dc = self.deflection_coefficients
        extra = {} if dc is None else {"deflection_coefficients": dc}
        np.savez(p, coefficients=self.coefficients, lo=self.lo, hi=self.hi, meta=json.dumps(meta), **extra)
        return p

    @classmethod
    def load(cls, path) -> DesignMap:
        """Read a map written by :meth:`save`."""
        from flapopt.model.wing_file import definition_from_dict

        try:
            with np.load(path, allow_pickle=False) as z:
                meta = json.loads(str(z["meta"]))
                coef, lo, hi = z["coefficients"], z["lo"], z["hi"]
                dcoef = z["deflection_coefficients"] if "deflection_coefficients" in z.files else None
        except (OSError, KeyError, ValueError) as exc:
            raise InputError(f"{path}: not a flapopt design map ({exc})") from None
        return cls(definition=definition_from_dict(meta["definition"], source=str(path)), n_modes=meta["n_modes"],
                   bounds={k: tuple(v) for k, v in meta["bounds"].items()}, coordinates=tuple(meta["coordinates"]),
                   lo=lo, hi=hi, fixed=meta["fixed"], degrees=tuple(meta["degrees"]), coefficients=coef,
                   moments={k: np.asarray(v) for k, v in meta["moments"].items()}, labels=tuple(meta["labels"]),
                   report=meta["report"], mesh_size=meta["mesh_size"], deflection_coefficients=dcoef)


def _box_ranges(defn: WingDefinition, full: dict) -> dict[str, tuple[float, float]]:
    """Range of each ratio over the box (monotone in every variable: the corners bound it)."""
    names = list(full)
    vals = {c: [] for c in _RATIOS}
    for corner in itertools.product(*[sorted(set(full[k])) for k in names]):
        r = _ratios(defn, dict(zip(names, corner, strict=True)))
        for c in _RATIOS:
            if r[c] is not None:
                vals[c].append(float(r[c]))
    return {c: (min(v), max(v)) for c, v in vals.items() if v}


def build_design_map(defn: WingDefinition, box: DesignBox | dict | None = None, *, n_modes: int = 3,
                     mesh_size: float | None = None, fit_tol: float = 1e-3, rb_tol: float = 1e-6,
                     max_nodes: int = 6000, seed: int = 0, cache: bool = True) -> DesignMap:
    """Build (or load from the disk cache) the design map of a wing over a box.

    Parameters
    ----------
    defn : WingDefinition
    box : DesignBox or dict, optional
        Bounds of the design variables (SI); default :meth:`DesignBox.around` (factor 2).
    n_modes : int
        Lowest modes in the map (≥ 2 so that the first torsion-like mode is usually in it).
    mesh_size : float, optional
        FE element size (m); default :func:`flapopt.fem.wing_modes.default_mesh_size`.
    fit_tol : float
        Interpolation target at held-out points: |Δω/ω| and |Δa_k|/|a_k| (strain peaks: 20×).
    rb_tol : float
        Rayleigh–Ritz target |Δω/ω| against full FE solves at random points.
    max_nodes : int
        Cap on the interpolation grid size.
    seed : int
        Random held-out points.
    cache : bool
        Reuse a map saved under ``$FLAPOPT_CACHE/design_maps`` (default
        ``~/.cache/flapopt/design_maps``, :mod:`flapopt.cache`), keyed by a SHA-256 of the definition, the box and the
        settings.
    """
    if isinstance(box, dict):
        box = DesignBox(box)
    box = box or DesignBox.around(defn)
    if isinstance(n_modes, bool) or int(n_modes) != n_modes or not 1 <= n_modes <= 12:
        raise InputError(f"n_modes must be an integer in [1, 12], got {n_modes!r}")
    h = check_mesh_size(defn, mesh_size)  # size and element count, before any FE work
    full = box.full(defn)
    for corner in (0, 1):  # the extreme struts must fit in the planform and be valid sections
        definition_at(defn, {k: v[corner] for k, v in full.items()})
    key = hashlib.sha256(json.dumps([defn.digest(), sorted(full.items()), n_modes, h, fit_tol, rb_tol, max_nodes,
                                     seed, CACHE_VERSION, MAP_LAYOUT], default=repr).encode()).hexdigest()[:32]
    path = _cache_dir() / f"{defn.name}-{key}.npz"
    if cache and path.exists():
        return DesignMap.load(path)
    with _single_thread_blas(), progress_bar(f"design map {defn.name}", unit="node") as bar:
        # many small dense eigenproblems: BLAS threads only add overhead
        dm = _build(defn, full, int(n_modes), h, fit_tol, rb_tol, max_nodes, seed, bar)
    if cache:
        path.parent.mkdir(parents=True, exist_ok=True)
        dm.save(path)
    return dm


def _single_thread_blas():
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # pragma: no cover - optional: slower on busy machines, same result
        import contextlib
        return contextlib.nullcontext()
    return threadpool_limits(1)


def _cache_dir() -> pathlib.Path:
    return cache_root() / "design_maps"


def progress_bar(desc: str, *, total: int | None = None, unit: str = "it"):
    """A tqdm bar on stderr (:func:`flapopt.progress.progress`: on when stderr is a terminal,
    ``FLAPOPT_PROGRESS=1``/``0`` forces it), never on stdout, so ``--json`` output stays JSON. A context
    manager; ``update(k)`` advances it."""
    from flapopt.progress import progress

    return progress(None, desc, total=total, unit=unit)


def _build(defn, full, n, h, fit_tol, rb_tol, max_nodes, seed, progress=None) -> DesignMap:
    fe = wing_fe(defn, h)
    rng = np.random.default_rng(seed)
    ranges = _box_ranges(defn, full)
    centre_vals = {k: math.sqrt(lo * hi) for k, (lo, hi) in full.items()}
    r_c = _ratios(defn, centre_vals)
    if not defn.point_masses:  # μ_p multiplies nothing
        ranges.pop("mup", None)
    active = [c for c, (lo, hi) in ranges.items() if hi > lo * (1 + 1e-9)]
    fixed = {c: float(r_c[c]) for c in _RATIOS if r_c[c] is not None and c not in active}
    lo = np.array([math.log(ranges[c][0]) for c in active])
    hi = np.array([math.log(ranges[c][1]) for c in active])
    D = len(active)
    sampler = _Sampler(defn, fe, n, fixed)

    def point(xi):  # xi in [-1, 1]^D -> ratio dict
        return {c: math.exp(lo[i] + 0.5 * (xi[i] + 1.0) * (hi[i] - lo[i])) for i, c in enumerate(active)}

    # 1. reduced basis: corners, centre, face centres; enrich where full FE disagrees
    seeds = [np.zeros(D)] + [np.array(c, float) for c in itertools.product((-1.0, 1.0), repeat=D)]
    seeds += [s * e for e in np.eye(D) for s in (-1.0, 1.0)]
    snaps = [sampler.full(point(x), n_extra=3)[1] for x in seeds]
    rb_err = []
    for _ in range(6):
        sampler.set_basis(np.hstack(snaps))
        checks = [rng.uniform(-1, 1, D) for _ in range(4)]
        worst, bad = 0.0, []
        for x in checks:
            p = point(x)
            lam_f, _ = sampler.full(p)
            lam_r, _, _ = sampler.reduced(p)
            e = float(np.max(np.abs(np.sqrt(lam_r / lam_f) - 1.0)))
            worst = max(worst, e)
            if e > rb_tol:
                bad.append(sampler.full(p, n_extra=3)[1])
        rb_err.append(worst)
        if not bad:
            break
        snaps += bad

    # 2. Chebyshev interpolation, degrees doubled per coordinate until the held-out error is met.
    # Chebyshev–Lobatto grids are nested (degree 2p contains the nodes of degree p, bit for bit:
    # π·2k/(2p) = π·k/p exactly), so every reduced solve is done once per node and reused by the finer
    # grids and by every round's held-out points; the mode signs are set per grid, as before. The
    # outputs of −φ_k are those of φ_k with â_k negated (the strain and deflection peaks are of |·|).
    solved: dict = {}
    a_cols = slice(n, 3 * n)

    def reduced_outputs(xi):
        key = tuple(float(x) for x in xi)
        hit = solved.get(key)
        if hit is None:
            p = point(xi)
            lam, Y, M = sampler.reduced(p)
            hit = solved[key] = (Y, M, sampler.outputs(lam, sampler.V @ Y, p))
        return hit

    def sample_grid(degs):
        grids = [_cheb_nodes(p) for p in degs]
        shape = tuple(p + 1 for p in degs)
        centre = tuple(p // 2 for p in degs)
        vals = np.empty(shape + (6 * n,))
        vecs: dict = {}
        seen = {centre}
        queue = deque([(centre, None)])
        while queue:
            idx, parent = queue.popleft()
            xi = np.array([grids[i][j] for i, j in enumerate(idx)])
            Y, M, raw = reduced_outputs(xi)
            if parent is None:  # sign convention at the centre: largest nodal deflection positive
                vert = (fe.T @ (sampler.V @ Y))[fe.nodal_dofs[0]]
                sg = np.sign(vert[np.argmax(np.abs(vert), axis=0), np.arange(n)])
            else:
                sg = np.sign(np.einsum("ik,ik->k", Y, M @ vecs[parent]))
                sg[sg == 0] = 1.0
            vecs[idx] = Y * sg
            row = raw.copy()
            row[a_cols] = raw[a_cols] * np.repeat(sg, 2)
            vals[idx] = row
            if progress is not None:
                progress.update(1)
            for d in range(D):
                for step in (-1, 1):
                    nb = list(idx)
                    nb[d] += step
                    nb = tuple(nb)
                    if 0 <= nb[d] < shape[d] and nb not in seen:
                        seen.add(nb)
                        queue.append((nb, idx))
        return vals, vecs

    def fit(vals, degs):
        C = vals
        for d, p in enumerate(degs):
            Vd = np.polynomial.chebyshev.chebvander(_cheb_nodes(p), p)
            C = np.moveaxis(np.tensordot(np.linalg.inv(Vd), np.moveaxis(C, d, 0), axes=(1, 0)), 0, d)
        return C

    def evaluate(C, degs, xi):
        out = C
        for d in reversed(range(D)):
            out = np.tensordot(out, np.polynomial.chebyshev.chebvander(np.array([xi[d]]), degs[d])[0], axes=(d, 0))
        return out

    degs = [8 if c == "kb" else 4 for c in active]
    tests = [rng.uniform(-1, 1, D) for _ in range(24)]
    history = []
    while True:
        vals, vecs = sample_grid(degs)
        C = fit(vals, degs)
        errs = np.zeros((len(tests), 5))
        for j, x in enumerate(tests):
            ref = reduced_outputs(x)[2]
            got = evaluate(C, degs, x)
            errs[j, 0] = np.max(np.abs(np.exp(0.5 * (got[:n] - ref[:n])) - 1.0))
            ar, ag = ref[n:3 * n].reshape(n, 2), got[n:3 * n].reshape(n, 2)
            na = np.linalg.norm(ar, axis=1)
            errs[j, 1] = np.max(np.minimum(np.linalg.norm(ag - ar, axis=1), np.linalg.norm(ag + ar, axis=1)) / na)
            errs[j, 2] = np.max(np.abs(np.exp(got[3 * n:4 * n] - ref[3 * n:4 * n]) - 1.0))
            errs[j, 3] = np.max(np.abs(np.exp(got[4 * n:5 * n] - ref[4 * n:5 * n]) - 1.0)) if defn.strut is not None \
                else 0.0
            errs[j, 4] = np.max(np.abs(np.exp(got[5 * n:] - ref[5 * n:]) - 1.0))
        worst = errs.max(axis=0)
        history.append({"degrees": list(degs), "nodes": int(np.prod([p + 1 for p in degs])),
                        "omega": float(worst[0]), "a": float(worst[1]), "membrane_strain": float(worst[2]),
                        "strut_strain": float(worst[3]), "deflection": float(worst[4])})
        if progress is not None:
            progress.set_postfix_str(f"degrees {degs}, omega error {worst[0]:.1e}")
        ok = worst[0] <= fit_tol and worst[1] <= fit_tol and worst[2] <= 20 * fit_tol and worst[3] <= 20 * fit_tol
        if ok or D == 0:
            break
        # refine the coordinate whose last two Chebyshev coefficient slices are largest, relative to
        # each output's largest coefficient (outputs have different scales); the peak deflection rides
        # along (reported, not driving the refinement: the other outputs' fits stay those of before)
        Cf = C[..., :5 * n]
        scale = np.max(np.abs(Cf.reshape(-1, Cf.shape[-1])), axis=0) + 1e-300
        tails = []
        for d in range(D):
            Cm = np.abs(np.moveaxis(Cf, d, 0))[-2:] / scale
            tails.append(float(np.max(Cm)))
        d_ref = int(np.argmax(tails))
        new = list(degs)
        new[d_ref] *= 2
        if np.prod([p + 1 for p in new]) > max_nodes:
            break
        degs = new
    # labels at the centre (full FE classification)
    from flapopt.fem.plate import classify

    _, V_c = sampler.full(point(np.zeros(D)))
    U = fe.T @ V_c
    _, _, mu_c, mup_c = sampler.ratios(point(np.zeros(D)))
    fr = classify(fe.points, fe.dm["p"] + mu_c * fe.dm["b"] + mup_c * fe.dm["pt"], U[fe.nodal_dofs[0]])
    labels = tuple(np.array(["bending", "torsion", "chordwise"])[np.argmax(fr, axis=1)].tolist())
    s = scales(defn)
    mp = defn._membrane_moments() / s["sigma0"]
    mb = defn._strut_moments() / s["m0"] if defn.strut is not None else np.zeros(4)
    moments = {"p": mp, "b": mb, "pt": defn._point_moments()}
    report = {"fit_tol": fit_tol, "rb_tol": rb_tol, "coordinates": active, "rb_basis_size": int(sampler.V.shape[1]),
              "rb_max_omega_error": rb_err,
              "fit_history": history, "fe_elements": fe.n_elements, "fe_dofs": fe.n_dofs}
    return DesignMap(definition=defn, n_modes=n, bounds={k: v for k, v in full.items() if v[1] > v[0]},
                     coordinates=tuple(active), lo=lo, hi=hi, fixed=fixed, degrees=tuple(degs),
                     coefficients=C[..., :5 * n], moments=moments, labels=labels, report=report, mesh_size=h,
                     deflection_coefficients=C[..., 5 * n:])

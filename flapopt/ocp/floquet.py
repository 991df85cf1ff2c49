"""A Floquet-stability constraint inside the NLP: ρ(Φ) ≤ 1 − margin for a periodic problem.

Declared by name on the OCP layer (:meth:`flapopt.ocp.OCP.constrain_floquet`); this module knows
no physics. The monodromy Φ and the stability conditions are CasADi expressions of the decision
vector w, so Ipopt gets their exact first and second derivatives.

**The monodromy of the collocated dynamics.** On interval k the collocation equations
G_k(x_k, X_k) = 0 (the defects, nx d rows) define the collocation states X_k(x_k) for given statics
and controls; the implicit-function theorem gives ∂X_k/∂x_k = −(∂G_k/∂X_k)⁻¹ ∂G_k/∂x_k and the
interval map M_k = ∂x_{k+1}/∂x_k = D₀ I + Σ_j D_j ∂X_kj/∂x_k (D the continuity weights). Then
Φ = M_{N−1} ⋯ M₀ (scaled coordinates; the multipliers do not depend on the scaling). This is
exactly :meth:`Collocation.monodromy`, the post-solve Floquet analysis, written symbolically: the
constraint holds the multipliers the solution reports. Each M_k is an SX function of interval k's
own variables (x_k, X_k, U_k, v_k), built from the interval's defect Jacobian; the linear solve
is symbolic (nx d ≤ a few tens). First derivatives are by AD; the Hessian is exact as well: AD inside
each interval map, the coupling between intervals through Φ = A_k M_k B_k in closed form
(:meth:`FloquetRows.expressions`) — CasADi's own Hessian of the chained product took minutes to build
for N = 40, nx = 4 (a dense 640 × 640 block of second derivatives).

**Why Liénard–Chipart on the Cayley transform.** The spectral radius is not differentiable where
two multipliers of largest modulus meet (a complex pair always has two). Of smooth formulations
that are *exact* (necessary and sufficient):

* a Lyapunov certificate P − AᵀPA ≻ 0 needs n(n+1) auxiliary variables, and P grows without bound
  as ρ(A) → 1 — exactly where an active constraint sits;
* Schur–Cohn / Jury conditions on the characteristic polynomial of A = Φ/ρ₀ (ρ₀ = 1 − margin) are
  polynomial in the entries of Φ, need no auxiliary variables, and are exact.

Here the Jury form is taken in its Routh–Hurwitz dual: with p(z) = det(zI − A) (Faddeev–LeVerrier)
and the Cayley transform z = (1 + s)/(1 − s), q(s) = (1 − s)ⁿ p((1 + s)/(1 − s)) = Σ b_m s^m has its
roots in the open left half plane iff p has its roots in the open unit disc; q is Hurwitz iff
(Liénard–Chipart) every b_m > 0 and the Hurwitz determinants Δ_{n−1}, Δ_{n−3}, … > 0. The rows of
the NLP are those quantities ≥ 0, each divided by ‖a‖^deg (a the coefficients of p, deg its degree
in them), which keeps the sign and bounds the magnitude for any Φ. At an active constraint a real
multiplier on the circle |μ| = ρ₀ makes b₀ (μ = +ρ₀) or b_n (μ = −ρ₀) zero, a complex pair Δ_{n−1}.
The determinants lose accuracy as n grows; :data:`MAX_STATES` bounds n.

**Neutral directions.** A forced system (time-dependent dynamics, e.g. prescribed kinematics) has
none. States driven by the others without feeding back (an integrator chain driven by a control)
have multipliers exactly 1 in a block-triangular Φ: leave them out with ``states=`` (by default the
OCP's ``periodic(stability_states=)``), the same selection as the post-solve analysis. An
autonomous system's phase multiplier is not exactly 1 in a collocated Φ and is not deflated here.
"""

from __future__ import annotations

import dataclasses
import math
from types import MappingProxyType

import casadi as ca
import numpy as np

from flapopt.errors import InputError

MAX_STATES = 8
"""Largest number of states the conditions are formed for (Hurwitz determinants up to 7 × 7)."""
ROW_NAME = "floquet"


@dataclasses.dataclass(frozen=True)
class FloquetConstraint:
    """ρ(Φ_sel) ≤ 1 − margin, declared on an OCP (:meth:`flapopt.ocp.OCP.constrain_floquet`).

    Attributes
    ----------
    margin : float
        In [0, 1): the multipliers' moduli are bounded by 1 − margin (dimensionless).
    states : tuple of str or None
        The states whose block of Φ is constrained (None: the OCP's stability states, else all).
    """

    margin: float
    states: tuple[str, ...] | None = None

    def __post_init__(self):
        m = self.margin
        if isinstance(m, bool) or not isinstance(m, int | float) or not (math.isfinite(m) and 0.0 <= m < 1.0):
            raise InputError(f"margin of the Floquet constraint must be a number in [0, 1), got {m!r}")

    @property
    def radius(self) -> float:
        """The bound 1 − margin on every multiplier's modulus."""
        return 1.0 - float(self.margin)


def characteristic_coefficients(A) -> list:
    """[a_n = 1, a_{n−1}, …, a_0] of det(zI − A) = Σ a_k z^k (Faddeev–LeVerrier), for SX, MX or DM (n, n)."""
    n = A.shape[0]
    coeff = [1]
    Mk = ca.DM.zeros(n, n)
    for k in range(1, n + 1):
        Mk = ca.mtimes(A, Mk) + coeff[-1] * ca.DM.eye(n)
        coeff.append(-ca.trace(ca.mtimes(A, Mk)) / k)
    return coeff


def cayley_matrix(n: int) -> np.ndarray:
    """T (n+1, n+1) with b = T a: b_m the coefficients of (1 − s)ⁿ p((1 + s)/(1 − s)) (ascending powers of s)
    from a_k those of p (ascending powers of z)."""
    T = np.zeros((n + 1, n + 1))
    for k in range(n + 1):
        poly = np.polynomial.polynomial.polymul(np.polynomial.polynomial.polypow([1.0, 1.0], k),
                                                np.polynomial.polynomial.polypow([1.0, -1.0], n - k))
        T[:, k] = np.r_[poly, np.zeros(n + 1 - poly.size)]
    return T


def hurwitz_determinants(b) -> list[tuple[int, object]]:
    """[(k, Δ_k)] for k = n − 1, n − 3, … ≥ 2 of q(s) = Σ b_m s^m (ascending list, degree n): the
    Liénard–Chipart determinants not already among the coefficients (Δ₁ = b_{n−1})."""
    n = len(b) - 1
    alpha = [b[n - i] for i in range(n + 1)]  # α_0 s^n + α_1 s^{n−1} + … + α_n
    out = []
    for k in range(n - 1, 1, -2):
        H = ca.SX.zeros(k, k) if isinstance(b[0], ca.SX) else ca.MX.zeros(k, k) if isinstance(b[0], ca.MX) \
            else ca.DM.zeros(k, k)
        for i in range(k):
            for j in range(k):
                m = 2 * (j + 1) - (i + 1)
                if 0 <= m <= n:
                    H[i, j] = alpha[m]
        out.append((k, ca.det(H)))
    return out


def stability_conditions(A) -> tuple[object, list[str]]:
    """The Liénard–Chipart rows of A (n, n): (vector (n + 1 + ⌊(n − 1)/2⌋,), labels); all ≥ 0 (and not all
    on 0) iff every eigenvalue of A lies in the closed unit disc; > 0 iff in the open one. Each row is
    divided by ‖a‖^deg (a the characteristic coefficients, deg the row's degree in them)."""
    n = A.shape[0]
    a_desc = characteristic_coefficients(A)
    a = [a_desc[n - k] for k in range(n + 1)]  # ascending powers of z
    norm = ca.sqrt(sum(ak * ak for ak in a))  # ≥ 1: a_n = 1
    T = cayley_matrix(n)
    b = [sum(T[m, k] * a[k] for k in range(n + 1) if T[m, k] != 0) for m in range(n + 1)]
    rows = [bm / norm for bm in b]
    labels = [f"b{m}" for m in range(n + 1)]
    for k, det in hurwitz_determinants(b):
        rows.append(det / norm**k)
        labels.append(f"hurwitz{k}")
    return ca.vertcat(*rows), labels


class FloquetRows:
    """The Floquet rows of one collocation NLP and their exact derivatives.

    Parameters
    ----------
    layout : flapopt.ocp.layout.Layout
    scheme : flapopt.ocp.schemes.CollocationScheme
    pieces : flapopt.ocp.assembly.Pieces
    spec : FloquetConstraint
    states : array of int
        Entries of the stacked state vector whose block of Φ is constrained (n of them, 1 ≤ n ≤ MAX_STATES).

    Attributes
    ----------
    labels : list of str
        One per row (``floquet b0``, …).
    columns : (nl, N) int
        Interval k's variables (x_k, vec X_k, vec U_k, v_k) as columns of w.
    """

    def __init__(self, layout, scheme, pieces, spec: FloquetConstraint, states: np.ndarray):
        L, d = layout, scheme.degree
        N, nx, nu, nv, nc = L.N, L.nx, L.nu, L.nv, L.nc
        self.spec, self.N, self.nx = spec, N, nx
        self.states = np.asarray(states, int)
        n = self.states.size
        if not 1 <= n <= MAX_STATES:
            raise InputError(f"the Floquet constraint takes 1 to {MAX_STATES} states, got {n}")
        C = L.columns
        cols = [C.xk[:, :N]]
        cols.append(np.concatenate([C.X[:, k * d:(k + 1) * d].ravel(order="F")[:, None] for k in range(N)], axis=1))
        if nu:
            cols.append(np.concatenate([C.U[:, k * d:(k + 1) * d].ravel(order="F")[:, None] for k in range(N)],
                                       axis=1))
        if nv:
            cols.append(C.v)
        self.columns = np.concatenate(cols, axis=0).astype(int)
        nl = self.columns.shape[0]
        self.nl = nl
        # interval k's map M_k = ∂x_{k+1}/∂x_k from the implicit-function theorem on its defects
        zl, c, s, n_int = ca.SX.sym("z", nl), ca.SX.sym("c", nc), ca.SX.sym("s"), ca.SX.sym("N")
        xk = zl[:nx]
        X = ca.reshape(zl[nx:nx + nx * d], nx, d)
        U = ca.reshape(zl[nx + nx * d:nx + nx * d + nu * d], nu, d)
        v = zl[nx + nx * d + nu * d:]
        nA = L.nA
        nz = pieces.nz if pieces.path_needs_z else 0
        JX, Jx = pieces.interval_jacobian(xk, X, U, v, c, ca.DM.zeros(nA), ca.DM.zeros(nA), s, n_int,
                                          ca.DM.zeros(nz))
        dX = -ca.solve(JX, Jx)
        D = scheme.D
        M = D[0] * ca.SX.eye(nx)
        for j in range(d):
            M = M + D[j + 1] * dX[j * nx:(j + 1) * nx, :]
        vecM = ca.vec(M)
        W = ca.SX.sym("W", nx * nx)
        self._m = ca.Function("floquet_interval", [zl, c, s, n_int], [vecM, ca.jacobian(vecM, zl)])
        self._mh = ca.Function("floquet_interval_hess", [zl, c, s, n_int, W],
                               [ca.hessian(ca.dot(W, vecM), zl)[0]])
        # the conditions as a function of Φ: value, ∂/∂vec Φ and, for the Hessian, ∇ and ∇² of λᵀg
        P = ca.SX.sym("Phi", nx, nx)
        sel = self.states.tolist()
        g, labels = stability_conditions(P[sel, sel] / spec.radius)
        self.labels = [f"{ROW_NAME} {lab}" for lab in labels]
        self.size = int(g.numel())
        lam = ca.SX.sym("lam", self.size)
        psi = ca.dot(lam, g)
        self._g = ca.Function("floquet_g", [P], [g, ca.jacobian(g, ca.vec(P))])
        hp, gp = ca.hessian(psi, ca.vec(P))
        self._gh = ca.Function("floquet_g_hess", [P, lam], [ca.reshape(gp, nx, nx), hp])
        self._s = ca.DM(np.arange(N) + L.grid_offset).T
        # selection E (nw, nl N): column k nl + i of the local vectors is column columns[i, k] of w
        rows = self.columns.ravel(order="F")
        self._E = ca.DM(ca.Sparsity.triplet(C.nw, nl * N, rows.tolist(), list(range(nl * N))), 1.0)
        # vec ordering swap: perm[c + nx d] = c nx + d (the columns of kron(C, R), see expressions)
        self._perm = [c_ * nx + d_ for d_ in range(nx) for c_ in range(nx)]

    def _local(self, w, c):
        Z = ca.reshape(w[self.columns.ravel(order="F").tolist()], self.nl, self.N)
        mapped = self._m.map(self.N, "serial")
        Mv, Jm = mapped(Z, ca.repmat(c, 1, self.N), self._s, ca.DM(float(self.N)))
        Ms = [ca.reshape(Mv[:, k], self.nx, self.nx) for k in range(self.N)]
        return Z, Ms, Jm

    @staticmethod
    def _products(Ms):
        """B_k = M_{k−1} ⋯ M₀ and A_k = M_{N−1} ⋯ M_{k+1}: Φ = A_k M_k B_k."""
        N, n = len(Ms), Ms[0].shape[0]
        B = [ca.MX.eye(n)]
        for k in range(N - 1):
            B.append(ca.mtimes(Ms[k], B[-1]))
        A = [ca.MX.eye(n)]
        for k in range(N - 1, 0, -1):
            A.insert(0, ca.mtimes(A[0], Ms[k]))
        return A, B, ca.mtimes(Ms[N - 1], B[N - 1])

    def expressions(self, w, c, lam):
        """(g (nf,), ∂g/∂w (nf, nw), triu ∇²_w λᵀg (nw, nw)) as MX of w (nw,), c (nc,), λ (nf,).

        Exact: with K_k = ∂vec Φ/∂vec M_k = B_kᵀ ⊗ A_k and Γ, ∇²ψ the gradient and Hessian of
        ψ(Φ) = λᵀg(Φ) (AD of the conditions), the Hessian with respect to the interval maps is
        K_kᵀ ∇²ψ K_l + S_kl, where S_kl (k < l) is the second derivative of ⟨Γ, Φ⟩ — Φ is linear in
        each M_k, and ∂²⟨Γ, A_l M_l C M_k B_k⟩/∂(M_l)_ab ∂(M_k)_cd = (A_lᵀ Γ B_kᵀ)_ad C_bc with
        C = M_{l−1} ⋯ M_{k+1}; then the chain rule through the interval maps M_k(z_k) (their
        Jacobians and second derivatives by AD, per interval).
        """
        N, nl, nx = self.N, self.nl, self.nx
        Z, Ms, Jm = self._local(w, c)
        A, B, Phi = self._products(Ms)
        g, dg = self._g(Phi)
        K = [ca.kron(B[k].T, A[k]) for k in range(N)]
        JgM = [ca.mtimes(dg, K[k]) for k in range(N)]  # (nf, nx²) per interval
        Jmk = [Jm[:, k * nl:(k + 1) * nl] for k in range(N)]
        Jz = ca.horzcat(*[ca.mtimes(JgM[k], Jmk[k]) for k in range(N)])
        Et = self._E.T
        J = ca.mtimes(Jz, Et)
        Gam, Hpsi = self._gh(Phi, lam)
        Wk = ca.horzcat(*[ca.mtimes(K[k].T, ca.vec(Gam)) for k in range(N)])
        Hm = self._mh.map(N, "serial")(Z, ca.repmat(c, 1, N), self._s, ca.DM(float(N)), Wk)
        # the interval maps' own curvature, then the coupling through Φ
        KJ = [ca.mtimes(K[k], Jmk[k]) for k in range(N)]  # ∂vec Φ/∂z_k (nx², nl)
        KJall = ca.horzcat(*KJ)
        Hz = ca.diagcat(*[Hm[:, k * nl:(k + 1) * nl] for k in range(N)]) + ca.mtimes([KJall.T, Hpsi, KJall])
        blocks = [[None] * N for _ in range(N)]
        for k in range(N):
            Cm = ca.MX.eye(nx)
            for l_ in range(k + 1, N):
                R = ca.mtimes([A[l_].T, Gam, B[k].T])
                S = ca.kron(Cm, R)[:, self._perm]  # rows vec M_l, columns vec M_k
                blocks[l_][k] = ca.mtimes([Jmk[l_].T, S, Jmk[k]])
                Cm = ca.mtimes(Ms[l_], Cm)
        low = ca.blockcat([[blocks[i][j] if blocks[i][j] is not None else ca.MX(nl, nl) for j in range(N)]
                           for i in range(N)])
        Hz = Hz + low + low.T
        H = ca.mtimes([self._E, Hz, Et])
        return g, J, ca.triu(H)

    def rows(self, w, c):
        """g (nf,) as MX of w, c (no derivatives)."""
        _, Ms, _ = self._local(w, c)
        return self._g(self._products(Ms)[2])[0]

    def monodromy(self, w, c) -> np.ndarray:
        """Φ (nx, nx) at a numeric w (nw,), c (nc,), from the same interval maps as the rows."""
        Z = np.asarray(w, float)[self.columns]
        Mv = np.asarray(self._m.map(self.N, "serial")(Z, np.tile(np.asarray(c, float)[:, None], (1, self.N)),
                                                       self._s, float(self.N))[0])
        Phi = np.eye(self.nx)
        for k in range(self.N):
            Phi = Mv[:, k].reshape(self.nx, self.nx, order="F") @ Phi
        return Phi


def constrained_states(ocp, spec: FloquetConstraint, names) -> np.ndarray:
    """Entries of the stacked state vector the constraint acts on: ``spec.states``, else the OCP's
    stability states, else all."""
    sel = spec.states if spec.states is not None else ocp._stability_states
    if sel is None:
        return np.arange(names.size("state"))
    return names.indices("state", sel)


def add_floquet_rows(nlp, pieces, assembled):
    """The assembled NLP of ``nlp`` with the Floquet rows appended after every row of its layout.

    Kernel modes: Ipopt's ``jac_g`` and ``hess_lag`` are the kernels' plus the Floquet rows'
    (:meth:`FloquetRows.expressions`); the expanded NLP appends the rows to g and lets CasADi
    differentiate the expanded graph.

    Returns
    -------
    (Assembled, FloquetRows)
    """
    ocp, L = nlp.ocp, nlp.layout
    spec = ocp.floquet_constraint
    if not L.periodic:
        raise InputError(f"constrain_floquet() needs a periodic problem: call periodic() on {ocp.name!r}")
    if L.nx == 0:
        raise InputError(f"constrain_floquet(): problem {ocp.name!r} has no states")
    fr = FloquetRows(L, nlp.scheme, pieces, spec, constrained_states(ocp, spec, L.names))
    prob = dict(assembled.problem)
    w, c = prob["x"], prob["p"]
    ng = assembled.ng
    lbg = np.r_[assembled.lbg, np.zeros(fr.size)]
    ubg = np.r_[assembled.ubg, np.full(fr.size, np.inf)]
    opts = dict(assembled.options)
    if assembled.jac_g is None:  # expanded
        prob["g"] = ca.vertcat(prob["g"], fr.rows(w, c))
        return dataclasses.replace(assembled, problem=MappingProxyType(prob), lbg=lbg, ubg=ubg), fr
    lam_f, lam = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", ng + fr.size)
    gf, Jf, Hf = fr.expressions(w, c, lam[ng:])
    g0, J0 = assembled.jac_g(w, c)
    prob["g"] = ca.vertcat(prob["g"], fr.rows(w, c))
    jac_g = ca.Function("nlp_jac_g", [w, c], [ca.vertcat(g0, gf), ca.vertcat(J0, Jf)], ["x", "p"], ["g", "jac_g_x"])
    H0 = opts["hess_lag"](w, c, lam_f, lam[:ng])
    hess = ca.Function("nlp_hess_l", [w, c, lam_f, lam], [ca.triu(H0 + Hf)], ["x", "p", "lam_f", "lam_g"],
                       ["hess_gamma_x_x"])
    opts.update(jac_g=jac_g, hess_lag=hess)
    return dataclasses.replace(assembled, problem=MappingProxyType(prob), options=MappingProxyType(opts), lbg=lbg,
                               ubg=ubg, jac_g=jac_g), fr

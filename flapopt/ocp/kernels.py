"""Per-interval NLP kernels with exact derivatives, compiled to C once per problem structure.

The collocation NLP is a sum of N identical interval blocks plus a few point terms. Instead of
expanding the whole NLP to SX and letting CasADi differentiate it (minutes of C if compiled, a slow
virtual machine if not), the interval block is written once as a function of its own variables,

    z_k = (x_k, v_k, a_k, X_k, U_k, x_{k+1}, a_{k+1}),

and four small kernels are derived from it by AD in SX:

``eval``  (z_k, c, s_k, N) -> (g_k, f_k)            rows of interval k and its objective share;
``jac``   (z_k, c, s_k, N) -> (g_k, ∂g_k/∂z_k, f_k, ∂f_k/∂z_k)   (nonzeros, fixed sparsity);
``grad``  (z_k, c, s_k, N) -> (f_k, ∂f_k/∂z_k);
``hess``  (z_k, c, s_k, N, σ, λ_k) -> ∇²_{z_k} (σ f_k + λ_kᵀ g_k)   (nonzeros, both triangles).

``s_k = k + grid_offset`` and ``N`` are inputs, so one compiled library serves every grid size
of a problem; the kernels' numeric constants are an input of the compiled code too
(:func:`lift_constants`, the same bits), so it also serves every problem with the same operations and
other numbers (a wing of another material, other scales). The kernels are ``map``-ped over the
intervals and their nonzeros scattered into the NLP's Jacobian and Hessian (sparse 0/1 matrices
built once), so the exact derivatives Ipopt
receives are the same as CasADi's own, assembled from compiled code of one interval. The point
terms (statics links, boundary and integral constraints, end-point path constraints, the rest of
the objective) are small and differentiated by CasADi as usual.

Modes (:class:`flapopt.ocp.Collocation` ``kernels=``): ``"compiled"`` (default; C from
``cc -O1``, cached in ``$FLAPOPT_CACHE/kernels`` by a hash of the kernels, falls back to ``"interpreted"`` without a
compiler), ``"interpreted"`` (the same kernels in CasADi's virtual machine), ``"expanded"``
(the whole NLP expanded to SX, derivatives by CasADi: the reference the kernels are tested against,
and the only mode when path constraints refer to point values, which couple the intervals).

Where each interval's variables and rows sit is the :class:`~flapopt.ocp.layout.Layout`'s to say:
``z_k`` is ordered by :data:`~flapopt.ocp.layout.INTERVAL_COLUMNS`, the interval's rows by
:data:`~flapopt.ocp.layout.INTERVAL_ROWS`.
"""

from __future__ import annotations

import hashlib
import json
import os
import pathlib
import shutil
import subprocess
import tempfile

import casadi as ca
import numpy as np

from flapopt.cache import cache_dir as shared_cache_dir
from flapopt.errors import CompilerUnavailable
from flapopt.ocp.layout import INTERVAL_ROWS

MODES = ("compiled", "interpreted", "expanded")
KERNEL_NAMES = ("eval", "jac", "grad", "hess")
FLAGS = ("-O1",)
SETUP_FLAGS = ("-O0",)
"""Flags of the functions CasADi calls once per solve (the evaluation kernel's Jacobian, for its set-up): their
speed does not matter, and unoptimised they compile in about a third of the time (2.4 s -> 0.6-0.8 s for the hawkmoth
co-design, of 11.5 s for its whole library). Without -ffast-math GCC's optimisation levels do not change a
result (x86-64 SSE2 arithmetic, no FMA contraction without -march): the kernels give the same bits at -O0 and -O1
(measured 2026-12-21 on every output of the four kernels)."""


def cache_dir() -> pathlib.Path:
    """Where compiled kernels are kept (:func:`flapopt.cache.cache_dir`)."""
    return shared_cache_dir("kernels")


class Kernels:
    """The interval kernels of one collocation NLP and their assembly.

    Parameters
    ----------
    layout : Layout
        Where each interval's variables sit in w (:meth:`~flapopt.ocp.layout.Columns.interval_columns`)
        and the local order of its variables and rows.
    pieces : Pieces
        The interval function (:class:`~flapopt.ocp.assembly.Pieces`).
    mode : {"compiled", "interpreted"}
    """

    def __init__(self, layout, pieces, mode: str = "compiled"):
        self.layout = layout
        self.pieces = pieces
        self.mode = mode
        self.note = mode
        # z_k's blocks (INTERVAL_COLUMNS) and, for each interval, where they sit in w
        self.local = layout.columns.interval_slices()
        self.nzl = sum(s.stop - s.start for s in self.local.values())
        self.gather = layout.columns.interval_columns()  # (nzl, N): global index of each local variable
        self.constants: dict[str, ca.DM] = {}  # a compiled kernel's constants, by kernel name
        self._structure_info: dict | None = None  # structure key and constants (:meth:`_structure`)
        self._lifted_kernels: list | None = None  # (lifted kernel, constants), built only when needed
        self._derive()
        if mode == "compiled":
            try:
                self._compile()
            except CompilerUnavailable as exc:
                self.mode, self.note = "interpreted", f"interpreted (fallback): {exc}"
                raise
        self._assembly()

    def _derive(self):
        L, P = self.layout, self.pieces
        d, nx, nu = L.degree, L.nx, L.nu
        z = ca.SX.sym("z", self.nzl)
        c, s, n_int = ca.SX.sym("c", L.nc), ca.SX.sym("s"), ca.SX.sym("N")
        part = {k: z[sl] for k, sl in self.local.items()}
        X, U = ca.reshape(part["X"], nx, d), ca.reshape(part["U"], nu, d)
        zz = ca.DM.zeros(0, 1)
        defect, xend, acc, g_int, quad = P.interval(part["xk"], X, U, part["v"], c, part["a"], part["a1"], s, n_int,
                                                    zz)
        rows = {"defects": defect, "continuity": xend - part["xk1"], "accumulators": acc, "path": g_int}
        g = ca.vertcat(*[rows[b] for b in INTERVAL_ROWS])
        f = ca.dot(P.inline_coefficients(c), quad[list(L.inline)]) if L.inline else ca.SX(0)
        f = ca.densify(ca.SX(f))
        self.ngl = int(g.numel())
        Jg, gf = ca.jacobian(g, z), ca.gradient(f, z)
        sig, lam = ca.SX.sym("sigma"), ca.SX.sym("lambda", self.ngl)
        H = ca.hessian(sig * f + ca.dot(lam, g), z)[0]
        self.sp_J, self.sp_H, self.sp_gf = Jg.sparsity(), H.sparsity(), ca.densify(gf).sparsity()
        nzs = lambda M: ca.vertcat(*M.nonzeros()) if M.nnz() else ca.SX(0, 1)  # noqa: E731
        ins = [z, c, s, n_int]
        self.K_eval = ca.Function("flapopt_kernel_eval", ins, ca.cse([g, f]))
        self.K_jac = ca.Function("flapopt_kernel_jac", ins, ca.cse([g, nzs(Jg), f, ca.densify(gf)]))
        self.K_grad = ca.Function("flapopt_kernel_grad", ins, ca.cse([f, ca.densify(gf)]))
        self.K_hess = ca.Function("flapopt_kernel_hess", [*ins, sig, lam], ca.cse([nzs(H)]))
        # the SX originals, for derived libraries (flapopt.ocp.stagewise)
        self.sx = {"eval": self.K_eval, "jac": self.K_jac, "grad": self.K_grad, "hess": self.K_hess}

    # -- C code, compiled once per structure -------------------------------------------------
    def key(self) -> str:
        """A hash of the kernels' structure: their operations, not the values of their constants (the library is
        compiled with the constants as an input, :func:`lift_constants`)."""
        return self._structure()["key"]

    def _structure(self) -> dict:
        """``{"key": structure hash, "constants": {kernel name: values}}``, read from the cache's index by a hash of
        these kernels with their numbers when it is there: lifting the constants is a Python pass over every
        instruction (0.15 s for the hover, 0.5 s for the co-design), this hash only a serialisation."""
        if self._structure_info is None:
            text = "".join(self.sx[k].serialize() for k in KERNEL_NAMES)
            index = cache_dir() / f"structure_{_digest(text)}.json"
            try:
                info = json.loads(index.read_text())
            except (OSError, ValueError):
                info = None
            if not self._valid_structure(info):
                lifted = self._lifted()
                info = {"key": _digest("".join(f.serialize() for f, _ in lifted)),
                        "constants": {f.name(): np.asarray(k, float).ravel().tolist() for f, k in lifted}}
                try:  # atomic: a concurrent reader sees the whole file or none
                    index.parent.mkdir(parents=True, exist_ok=True)
                    part = index.with_suffix(f".{os.getpid()}.part")
                    part.write_text(json.dumps(info))
                    os.replace(part, index)
                except OSError:
                    pass  # a read-only cache: lifted again next time
            self._structure_info = info
        return self._structure_info

    def _valid_structure(self, info) -> bool:
        """The index entry has a key and, for every kernel, as many constants as it has."""
        if not (isinstance(info, dict) and isinstance(info.get("key"), str) and isinstance(info.get("constants"),
                                                                                            dict)):
            return False
        for f in self.sx.values():
            vals = info["constants"].get(f.name())
            if not (isinstance(vals, list) and len(vals) == _constant_count(f)
                    and all(isinstance(v, float) for v in vals)):
                return False
        return True

    def _lifted(self):
        if self._lifted_kernels is None:
            self._lifted_kernels = [lift_constants(self.sx[k]) for k in KERNEL_NAMES]
        return self._lifted_kernels

    def build_library(self) -> str:
        """Compile the library of these kernels' structure into the cache, unless it is there; its path. These
        kernels are left as they are (a worker can build a library for the problems built after it)."""
        lib = cache_dir() / f"kernels_{self.key()}.so"
        if lib.exists():
            return str(lib)
        lifted = self._lifted()
        # CasADi's own set-up (multipliers of the final point) differentiates the evaluation kernel
        # once: give the external its Jacobian under the name CasADi looks for ("jac_" + name)
        return compile_library([f for f, _ in lifted], lib.stem, setup=[lifted[0][0].jacobian()])

    def _compile(self):
        # the kernels of problems that differ only in numbers (scales, limits, a material's data) have the same
        # operations: with the constants as an input one library serves them all
        self.library = self.build_library()
        self.constants = {name: ca.DM(vals) for name, vals in self._structure()["constants"].items()}
        self.K_eval, self.K_jac, self.K_grad, self.K_hess = (
            ca.external(self.sx[k].name(), self.library, {"is_diff_in": [True] * self.sx[k].n_in() + [False]})
            for k in KERNEL_NAMES)

    def _map(self, K):
        """``K`` mapped over the N intervals (a compiled kernel is given its constants, the same for every interval)."""
        N = self.layout.N
        if K.name() not in self.constants:
            return K.map(N, "serial")
        const = ca.repmat(self.constants[K.name()], 1, N)
        mapped = K.map(N, "serial")
        return lambda *args: mapped(*args, const)

    # -- scatter of the interval nonzeros into the NLP's matrices ----------------------------------
    def _assembly(self):
        N, nw = self.layout.N, self.layout.columns.nw
        rows_l, cols_l = (np.asarray(a, dtype=int) for a in self.sp_J.get_triplet())
        n_stage = N * self.ngl
        grow = (rows_l[:, None] + self.ngl * np.arange(N)[None, :]).ravel(order="F")
        gcol = self.gather[cols_l, :].ravel(order="F")
        self.J_stage = _scatter(n_stage, nw, grow, gcol)
        hr, hc = (np.asarray(a, dtype=int) for a in self.sp_H.get_triplet())
        Hr, Hc = self.gather[hr, :].ravel(order="F"), self.gather[hc, :].ravel(order="F")
        upper = Hr <= Hc  # each local pair appears in both triangles: keep the one that is upper globally
        self.H_stage = _scatter(nw, nw, Hr, Hc, keep=upper)
        gfr = np.arange(self.nzl)
        self.gf_stage = _scatter(nw, 1, self.gather[gfr, :].ravel(order="F"), np.zeros(self.nzl * N, int))

    def defect_jacobians(self, w: np.ndarray, c: np.ndarray):
        """Numeric (∂defects/∂vec X_k (N, m, m), ∂defects/∂x_k (N, m, nx)), m = nx d, from the Jacobian kernel."""
        L = self.layout
        N = L.N
        if not hasattr(self, "_jac_num"):
            self._jac_num = self._map(self.K_jac)
            rows, cols = (np.asarray(a, dtype=int) for a in self.sp_J.get_triplet())
            self._jac_rc = (rows, cols)
        Z = np.asarray(w, float)[self.gather]
        s = np.arange(N)[None, :] + L.grid_offset
        _, Jnz, _, _ = self._jac_num(Z, np.tile(np.asarray(c, float)[:, None], (1, N)), s, float(N))
        rows, cols = self._jac_rc
        dense = np.zeros((N, self.ngl, self.nzl))
        dense[:, rows, cols] = np.asarray(Jnz).T
        r = L.rows.local("defects")
        return dense[:, r, self.local["X"]], dense[:, r, self.local["xk"]]

    def stage_inputs(self, w, c):
        """(Z (nzl, N), C (nc, N), s (1, N), N) for the mapped kernels, MX."""
        N = self.layout.N
        Z = ca.reshape(w[self.gather.ravel(order="F").tolist()], self.nzl, N)
        s = ca.DM(np.arange(N) + self.layout.grid_offset).T
        return Z, ca.repmat(c, 1, N), s, ca.DM(float(N))

    def stage_eval(self, w, c):
        """(g_stage (N ngl,), f_stage scalar) of the intervals, MX."""
        g, f = self._map(self.K_eval)(*self.stage_inputs(w, c))
        return ca.vec(g), ca.sum2(f)

    def stage_jacobian(self, w, c):
        """(g, ∂g/∂w sparse (N ngl, nw), f, ∇f (nw,)) of the intervals, MX."""
        g, Jnz, f, gf = self._map(self.K_jac)(*self.stage_inputs(w, c))
        return ca.vec(g), self.J_stage(ca.vec(Jnz)), ca.sum2(f), self.gf_stage(ca.vec(gf))

    def stage_gradient(self, w, c):
        """(f, ∇f (nw,)) of the intervals' objective share, MX."""
        f, gf = self._map(self.K_grad)(*self.stage_inputs(w, c))
        return ca.sum2(f), self.gf_stage(ca.vec(gf))

    def stage_hessian(self, w, c, sigma, lam_stage):
        """Upper triangle of Σ_k ∇²(σ f_k + λ_kᵀ g_k), sparse (nw, nw), MX."""
        N = self.layout.N
        Z, C, s, n = self.stage_inputs(w, c)
        Hnz = self._map(self.K_hess)(Z, C, s, n, ca.repmat(sigma, 1, N), ca.reshape(lam_stage, self.ngl, N))
        return self.H_stage(ca.vec(Hnz))


def _digest(text: str) -> str:
    """The cache's hash of a kernel text: CasADi's version and the compiler flags are part of it."""
    return hashlib.sha256((text + ca.__version__ + " ".join(FLAGS + SETUP_FLAGS)).encode()).hexdigest()[:24]


def lift_constants(f: ca.Function) -> tuple[ca.Function, ca.DM]:
    """``f`` (an SX Function) with its numeric constants as one more input, ``constants``, and their values.

    The lifted function performs the same operations in the same order on the same values, so it gives the same
    bits (tested); its operations, and so its C code, no longer depend on the numbers a problem was built with.
    The constants input is not differentiable (``is_diff_in``): derivatives with respect to it are structurally zero.
    A function that calls other functions (SX call nodes) keeps its constants: its ``constants`` input is empty.
    """
    n_in = f.n_in()
    ins = [ca.SX.sym(f.name_in(i), f.sparsity_in(i)) for i in range(n_in)]
    opts = {"is_diff_in": [True] * n_in + [False]}
    names = ([*f.name_in(), "constants"], f.name_out())
    ids = [f.instruction_id(k) for k in range(f.n_instructions())]
    if getattr(ca, "OP_CALL", None) in ids:  # the instruction walk below knows only scalar operations
        return ca.Function(f.name(), [*ins, ca.SX.sym("constants", 0)], f.call(ins), *names, opts), ca.DM(0, 1)
    kvec = ca.SX.sym("constants", sum(op == ca.OP_CONST for op in ids))
    values, work, outs = [], {}, [ca.SX(f.sparsity_out(i)) for i in range(f.n_out())]
    nz_in = [i.nonzeros() for i in ins]
    out_nz = [[ca.SX(0)] * f.nnz_out(i) for i in range(f.n_out())]
    for k, op in enumerate(ids):
        if op == ca.OP_CONST:
            work[f.instruction_output(k)[0]] = kvec[len(values)]
            values.append(f.instruction_constant(k))
        elif op == ca.OP_INPUT:
            i, j = f.instruction_input(k)
            work[f.instruction_output(k)[0]] = nz_in[i][j]
        elif op == ca.OP_OUTPUT:
            i, j = f.instruction_output(k)
            out_nz[i][j] = work[f.instruction_input(k)[0]]
        else:
            args = f.instruction_input(k)
            work[f.instruction_output(k)[0]] = (ca.SX.binary(op, work[args[0]], work[args[1]]) if len(args) == 2
                                                else ca.SX.unary(op, work[args[0]]))
    for i in range(f.n_out()):
        if out_nz[i]:
            outs[i] = ca.SX(f.sparsity_out(i), ca.vertcat(*out_nz[i]))
    return ca.Function(f.name(), [*ins, kvec], outs, *names, opts), ca.DM(values)


def _constant_count(f: ca.Function) -> int:
    """How many constants :func:`lift_constants` makes an input of ``f`` (none where ``f`` has call nodes)."""
    ids = [f.instruction_id(k) for k in range(f.n_instructions())]
    return 0 if getattr(ca, "OP_CALL", None) in ids else sum(op == ca.OP_CONST for op in ids)


def compile_library(functions, stem: str, *, setup=()) -> str:
    """C of ``functions`` (and of ``setup``, the functions called once per solve, with :data:`SETUP_FLAGS`) compiled
    into ``cache_dir()/stem.so`` (once: later calls find the file); the path. The two parts are compiled side by
    side, then linked.

    Raises :class:`~flapopt.errors.CompilerUnavailable` without a working C compiler."""
    lib = cache_dir() / f"{stem}.so"
    if not lib.exists():
        cc = shutil.which(os.environ.get("CC", "cc")) or shutil.which("gcc")
        if cc is None:
            raise CompilerUnavailable("compiled kernels need a C compiler (cc or gcc) on PATH; none found")
        with tempfile.TemporaryDirectory() as tmp:
            units = [(f"flapopt_kernels_{i}", fs, flags)
                     for i, (fs, flags) in enumerate(((functions, FLAGS), (setup, SETUP_FLAGS))) if fs]
            jobs = []
            for name, fs, flags in units:
                cg = ca.CodeGenerator(f"{name}.c", {"with_header": False})
                for f in fs:
                    cg.add(f)
                cg.generate(tmp + os.sep)
                src, obj = os.path.join(tmp, f"{name}.c"), os.path.join(tmp, f"{name}.o")
                jobs.append(subprocess.Popen([cc, "-fPIC", "-c", *flags, src, "-o", obj], stdout=subprocess.PIPE,
                                             stderr=subprocess.PIPE, text=True))
            errors = [job.communicate()[1] for job in jobs]  # wait for both before judging either
            for job, err in zip(jobs, errors, strict=True):
                if job.returncode != 0:
                    raise CompilerUnavailable(f"the C compiler failed ({cc}): {err.strip()[:300]}")
            part = lib.with_suffix(f".{os.getpid()}.part")
            res = subprocess.run([cc, "-shared", *(os.path.join(tmp, f"{n}.o") for n, _, _ in units), "-o", str(part)],
                                 capture_output=True, text=True)
            if res.returncode != 0:
                raise CompilerUnavailable(f"the C compiler failed ({cc}): {res.stderr.strip()[:300]}")
            os.replace(part, lib)  # atomic: concurrent builds never load a half-written library
    return str(lib)


class _scatter:
    """A sparse (nrow, ncol) matrix from stacked local nonzeros: duplicates summed, some dropped."""

    def __init__(self, nrow: int, ncol: int, rows: np.ndarray, cols: np.ndarray, keep: np.ndarray | None = None):
        rows, cols = np.asarray(rows, int), np.asarray(cols, int)
        keep = np.ones(rows.size, bool) if keep is None else np.asarray(keep, bool)
        lin = cols[keep].astype(np.int64) * nrow + rows[keep]  # column-major order = CasADi's nonzero order
        uniq, inv = np.unique(lin, return_inverse=True)
        ucols, urows = np.divmod(uniq, nrow)
        colind = np.searchsorted(ucols, np.arange(ncol + 1))
        self.sparsity = ca.Sparsity(nrow, ncol, colind.astype(int).tolist(), urows.astype(int).tolist())
        src = np.flatnonzero(keep)
        self.S = ca.DM(ca.Sparsity.triplet(uniq.size, rows.size, inv.tolist(), src.tolist()),
                       np.ones(src.size))

    def __call__(self, nz_stacked) -> ca.MX:
        return ca.MX(self.sparsity, ca.mtimes(self.S, nz_stacked))

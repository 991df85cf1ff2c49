"""Compiled NLP functions, cached on disk (opt-in).

CasADi evaluates the expanded SX functions of an NLP in its virtual machine; for the hover
problem the exact Hessian of the Lagrangian is about two thirds of the solve time. Generating C
for the NLP's functions and compiling it with the system C compiler (``cc -O1``) makes the
solve about 2.3× faster, but compiling takes minutes for the hover NLP. So it is done once per
problem *structure* and cached: the key is the SHA-256 of the serialised NLP graph (with the
CasADi version and the flags), which changes with the grid, the model and anything that shapes
the functions, not with the fixed parameters or the starts.

Cache directory: ``$FLAPOPT_CACHE`` or ``~/.cache/flapopt/nlp``.
"""

from __future__ import annotations

import hashlib
import os
import pathlib
import shutil
import subprocess
import tempfile

import casadi as ca

from flapopt.errors import CompilerUnavailable


def cache_dir() -> pathlib.Path:
    d = pathlib.Path(os.environ.get("FLAPOPT_CACHE", pathlib.Path.home() / ".cache" / "flapopt" / "nlp"))
    d.mkdir(parents=True, exist_ok=True)
    return d


def structure_key(nlp: dict, flags: tuple[str, ...] = ("-O1",)) -> str:
    """SHA-256 key of an NLP's structure: its serialised expression graph, CasADi version and flags."""
    f = ca.Function("nlp_key", [nlp["x"], nlp["p"]], [nlp["f"], nlp["g"]])
    text = f.serialize() + ca.__version__ + " ".join(flags)
    return hashlib.sha256(text.encode()).hexdigest()[:24]


def compiled_library(make_solver, nlp: dict, *, flags: tuple[str, ...] = ("-O1",),
                     verbose: bool = True) -> pathlib.Path:
    """Shared library with the C code of an NLP's functions, from the cache or compiled now.

    Parameters
    ----------
    make_solver : callable
        ``() -> nlpsol`` instance; called only on a cache miss (its functions are generated
        with ``generate_dependencies``).
    nlp : dict
        The NLP (``x``, ``p``, ``f``, ``g``) whose :func:`structure_key` names the library.
    flags : tuple of str
        Compiler flags.

    Returns
    -------
    pathlib.Path of the ``.so``; pass it to ``casadi.nlpsol(name, "ipopt", path, opts)``.
    """
    lib = cache_dir() / f"nlp_{structure_key(nlp, flags)}.so"
    if lib.exists():
        return lib
    solver = make_solver()
    cc = shutil.which(os.environ.get("CC", "cc")) or shutil.which("gcc")
    if cc is None:
        raise CompilerUnavailable("compiled kernels need a C compiler (cc or gcc) on PATH; none found")
    with tempfile.TemporaryDirectory() as tmp:
        cwd = os.getcwd()
        try:
            os.chdir(tmp)  # generate_dependencies writes into the working directory
            solver.generate_dependencies("flapopt_nlp.c", {"with_header": False})
        finally:
            os.chdir(cwd)
        src = pathlib.Path(tmp) / "flapopt_nlp.c"
        if verbose:
            size = src.stat().st_size / 1e6
            print(f"flapopt: compiling the NLP once for this problem structure ({size:.0f} MB of C); cached as {lib}",
                  flush=True)
        part = lib.with_suffix(f".{os.getpid()}.part")
        subprocess.run([cc, "-fPIC", "-shared", *flags, str(src), "-o", str(part)], check=True)
        os.replace(part, lib)  # atomic: concurrent builds never load a half-written library
    return lib

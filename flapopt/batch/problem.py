"""Problem references: resolve ``"package.module:factory"`` or ``"problems/script.py"``.

The problem protocol (see ``docs/batch.md``): the factory is called once per problem
structure as ``factory(**fixed_settings)`` and returns an object with

``parameters``
    dict ``name -> default`` of the solve parameters; the runner rejects sweep
    parameters that are not in it.
``solve(params, *, start, seed, max_iter, warm_start) -> Solution | dict``
    one solve, returning a :class:`flapopt.ocp.Solution` (the one result type of every solve;
    the store keeps its :meth:`~flapopt.ocp.Solution.to_record`) or, for problems outside
    flapopt's OCP layer, a JSON-serialisable dict with ``status`` (str), ``success``
    (bool), ``objective`` (float or None), ``x`` (list of floats), ``iterations`` (int),
    ``solve_time_s`` (float) and ``outputs`` (dict of scalars).  The continuation helpers
    pass the previous result back as ``warm_start`` (the Solution itself, or the dict with
    its extra keys).

Optional attributes (see ``docs/batch.md``): ``parameter_info`` (name -> type and range rules,
checked for every expanded case before any solve), ``validate(params)`` (raise to refuse a
parameter set) and ``default_time_limit_s``.

A script reference names a Python file (relative to the spec file, else to the current
directory) that defines a module-level ``build_problem(**fixed_settings)``.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import math
import os
import sys
from pathlib import Path
from typing import Any

from flapopt.errors import InputError

__all__ = ["resolve_reference", "load_factory", "build_problem", "normalise_result", "REQUIRED_KEYS"]

REQUIRED_KEYS = ("status", "success", "objective", "x", "iterations", "solve_time_s", "outputs")


def resolve_reference(ref: str, base_dir: str | Path | None = None) -> dict:
    """Resolve a problem reference into a picklable description for the workers.

    Parameters
    ----------
    ref : str
        ``"package.module:factory"`` or a path to a ``.py`` script.
    base_dir : str or pathlib.Path, optional
        Directory tried first for a relative script path (the spec's directory); the
        current directory is tried next.

    Returns
    -------
    dict
        ``{"ref", "key", "module", "attr", "path", "sys_path"}``; ``key`` identifies the
        problem code in worker caches.

    Raises
    ------
    flapopt.errors.InputError
        If a script path does not exist or the reference is malformed.
    """
    base = Path(base_dir) if base_dir is not None else Path.cwd()
    sys_path = [str(base.resolve()), str(Path.cwd().resolve())]
    if ref.endswith(".py"):
        candidates = [Path(ref)] if Path(ref).is_absolute() else [base / ref, Path.cwd() / ref]
        for path in candidates:
            if path.is_file():
                path = path.resolve()
                return {"ref": ref, "key": f"script:{path}", "module": None, "attr": "build_problem",
                        "path": str(path), "sys_path": [str(path.parent), *sys_path]}
        tried = ", ".join(str(p) for p in candidates)
        raise InputError(f"problem script {ref!r} not found (tried {tried})")
    module, sep, attr = ref.partition(":")
    if not sep or not module or not attr or not all(p.isidentifier() for p in module.split(".")):
        raise InputError(f"problem must be 'package.module:factory' or a path to a .py script, got {ref!r}")
    return {"ref": ref, "key": f"module:{ref}", "module": module, "attr": attr, "path": None, "sys_path": sys_path}


def load_factory(resolved: dict):
    """Import the factory of a resolved reference (see :func:`resolve_reference`).

    Parameters
    ----------
    resolved : dict
        Output of :func:`resolve_reference`.

    Returns
    -------
    callable
        The problem factory.
    """
    for entry in resolved.get("sys_path", []):
        if entry not in sys.path and os.path.isdir(entry):
            sys.path.append(entry)
    if resolved["path"] is not None:
        path = resolved["path"]
        name = "flapopt_batch_problem_" + hashlib.sha256(path.encode()).hexdigest()[:12]
        module = sys.modules.get(name)
        if module is None:
            if not os.path.isfile(path):
                raise FileNotFoundError(f"problem script {path} does not exist on this machine")
            spec = importlib.util.spec_from_file_location(name, path)
            module = importlib.util.module_from_spec(spec)
            sys.modules[name] = module
            try:
                spec.loader.exec_module(module)
            except BaseException:
                del sys.modules[name]
                raise
    else:
        module = importlib.import_module(resolved["module"])
    factory = getattr(module, resolved["attr"], None)
    if not callable(factory):
        raise AttributeError(f"problem {resolved['ref']!r} does not define a callable {resolved['attr']!r}")
    return factory


def build_problem(resolved: dict, fixed: dict):
    """Build a problem object and check that it follows the protocol.

    Parameters
    ----------
    resolved : dict
        Output of :func:`resolve_reference`.
    fixed : dict
        Keyword arguments of the factory.

    Returns
    -------
    object
        The problem, with ``parameters`` and ``solve``.
    """
    problem = load_factory(resolved)(**fixed)
    if not isinstance(getattr(problem, "parameters", None), dict) or not callable(getattr(problem, "solve", None)):
        raise TypeError(f"problem {resolved['ref']!r} must return an object with a dict `parameters` and `solve()`")
    return problem


def normalise_result(result: Any) -> dict:
    """Check a ``solve()`` result and coerce it to plain JSON types.

    Parameters
    ----------
    result : Any
        What the problem's ``solve`` returned.

    Returns
    -------
    dict
        The required keys with plain Python types (non-finite objectives become None,
        non-scalar outputs are dropped); other keys are kept under ``"extra"``.

    Raises
    ------
    TypeError
        If ``result`` is not a dict or misses a required key.
    """
    if callable(getattr(result, "to_record", None)):  # a flapopt.ocp.Solution
        original = result
        result = dict(result.to_record(), result=original)
    if not isinstance(result, dict):
        raise TypeError(f"solve() must return a Solution or a dict, got {type(result).__name__}")
    missing = [k for k in REQUIRED_KEYS if k not in result]
    if missing:
        raise TypeError(f"solve() result misses key(s) {', '.join(missing)}")
    objective = result["objective"]
    objective = None if objective is None else float(objective)
    if objective is not None and not math.isfinite(objective):
        objective = None
    outputs = {}
    for key, value in dict(result["outputs"] or {}).items():
        scalar = _scalar(value)
        if scalar is not _DROP:
            outputs[str(key)] = scalar
    x = [float(v) for v in (result["x"] if result["x"] is not None else [])]
    return {
        "status": str(result["status"]),
        "success": bool(result["success"]),
        "objective": objective,
        "x": [v if math.isfinite(v) else None for v in x],
        "iterations": int(result["iterations"]) if result["iterations"] is not None else None,
        "solve_time_s": _finite_or_none(result["solve_time_s"]),
        "outputs": outputs,
        "extra": {k: v for k, v in result.items() if k not in REQUIRED_KEYS},
    }


_DROP = object()


def _finite_or_none(value):
    if value is None:
        return None
    v = float(value)
    return v if math.isfinite(v) else None


def _scalar(value):
    if value is None or isinstance(value, str | bool):
        return value
    try:
        v = float(value)
    except (TypeError, ValueError):
        return _DROP
    if isinstance(value, int) and not isinstance(value, bool):
        return int(value)
    return v if math.isfinite(v) else None

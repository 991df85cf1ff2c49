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
parameter set) and ``default_time_limit_s``.  The *factory* may carry ``fixed_info`` (setting
name -> rule, the same rules): the ``[fixed]`` settings are checked against it before the
factory is called, so a grid the problem cannot use is refused before it is built.

A script reference names a Python file (relative to the spec file, else to the current
directory) that defines a module-level ``build_problem(**fixed_settings)``.  Importing it must
only define things: a script that raises or calls ``sys.exit`` while being imported is a
:class:`ProblemLoadError` (the batch fails, exit status 1), never a silent end of the batch.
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

from flapopt.batch.rules import check_value, describe_rule, fixed_rules
from flapopt.errors import FlapoptRuntimeError, InputError

__all__ = ["resolve_reference", "load_factory", "build_problem", "check_fixed", "normalise_result", "REQUIRED_KEYS",
           "ProblemLoadError"]


class ProblemLoadError(FlapoptRuntimeError):
    """The problem's code failed while being imported (an exception, ``sys.exit``), or its factory
    called ``sys.exit``: the batch cannot run (exit status 1), whatever the spec says."""

    kind = "problem failed to load"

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


def _one_line(text) -> str:
    return " ".join(str(text).split())


def _import_failure(what: str, exc: BaseException) -> ProblemLoadError:
    if isinstance(exc, SystemExit):
        return ProblemLoadError(f"{what} called sys.exit({exc.code!r}) while being imported; a problem script "
                                "must only define build_problem (put its own work under "
                                "`if __name__ == \"__main__\":`)")
    return ProblemLoadError(f"{what} raised {type(exc).__name__} while being imported: {_one_line(exc)}")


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

    Raises
    ------
    ProblemLoadError
        If importing the script or module raises or calls ``sys.exit``.
    flapopt.errors.InputError
        If a module reference names a module that does not exist.
    AttributeError
        If the factory is missing.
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
            except BaseException as exc:
                del sys.modules[name]
                if isinstance(exc, KeyboardInterrupt):
                    raise
                raise _import_failure(f"problem script {path!r}", exc) from exc
    else:
        target = resolved["module"]
        try:
            module = importlib.import_module(target)
        except KeyboardInterrupt:
            raise
        except ModuleNotFoundError as exc:
            missing = exc.name or ""
            if target == missing or target.startswith(missing + "."):  # the reference itself, not an import in it
                raise InputError(f"problem {resolved['ref']!r}: no module named {missing!r} "
                                 "(give package.module:factory of an importable module, or a .py script)") from exc
            raise _import_failure(f"problem module {target!r}", exc) from exc
        except BaseException as exc:
            raise _import_failure(f"problem module {target!r}", exc) from exc
    factory = getattr(module, resolved["attr"], None)
    if not callable(factory):
        raise AttributeError(f"problem {resolved['ref']!r} does not define a callable {resolved['attr']!r}")
    return factory


def check_fixed(factory, fixed: dict, ref: str = "problem") -> None:
    """Check the ``[fixed]`` settings against the factory's ``fixed_info`` rules, if it declares them.

    With ``fixed_info``, every setting must be one it names and satisfy its rule (see
    :func:`flapopt.batch.rules.parameter_rules`); without it, the factory alone decides.

    Raises
    ------
    flapopt.errors.InputError
        Naming the ``[fixed]`` setting, its value and what is allowed.
    """
    rules = fixed_rules(getattr(factory, "fixed_info", None), problem=ref)
    if rules is None:
        return
    unknown = sorted(set(fixed) - set(rules))
    if unknown:
        raise InputError(f"unknown [fixed] setting(s) {', '.join(map(repr, unknown))} for problem {ref!r}; "
                         f"known: {', '.join(sorted(rules)) or '(none)'}")
    for name, value in fixed.items():
        if not check_value(value, rules[name]):
            raise InputError(f"[fixed] {name} = {value!r} is not allowed for problem {ref!r}: it must be "
                             f"{describe_rule(rules[name])}")


def build_problem(resolved: dict, fixed: dict):
    """Build a problem object and check that it follows the protocol.

    The ``[fixed]`` settings are checked against the factory's ``fixed_info`` first
    (:func:`check_fixed`), so a refused setting never reaches the factory.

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

    Raises
    ------
    ProblemLoadError
        If the problem's code fails to import, or the factory calls ``sys.exit``.
    flapopt.errors.InputError
        If a ``[fixed]`` setting is refused by ``fixed_info``.
    """
    factory = load_factory(resolved)
    check_fixed(factory, fixed, resolved["ref"])
    try:
        problem = factory(**fixed)
    except SystemExit as exc:  # would end the batch (or the worker) without a word
        raise ProblemLoadError(f"the factory of problem {resolved['ref']!r} called sys.exit({exc.code!r})") from exc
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

"""Batch specifications: parse a TOML spec and expand it into cases with stable hashes.

A spec names a problem, the fixed (structural) settings passed to the problem factory,
constant solve parameters, a sweep and a number of starts per sweep point::

    problem = "problems/hover_power.py"      # or "package.module:factory"
    name = "hover multistart"
    starts = 5                               # starts per sweep point (default 1)
    seed = 0                                 # base seed of the starts (default 0)
    max_iter = 500                           # Ipopt iteration limit (optional)

    [fixed]                                  # build_problem(**fixed)
    n_intervals = 40

    [params]                                 # constant solve parameters
    preset = "hawkmoth"

    [sweep]
    method = "grid"                          # grid | list | random | lhs
    [sweep.parameters]
    omega1 = [150.0, 160.0, 170.0]           # or {low = 150, high = 170, num = 3, log = false}

    [run]                                    # execution only; does not change case hashes
    time_limit_s = 60
    retries = 2
    lease_s = 60

``random`` and ``lhs`` sweeps take ``samples`` (and an optional ``seed``) and give each
parameter as ``{low = ..., high = ..., log = false}``; a ``list`` sweep gives the points
as ``[[sweep.cases]]`` tables.

The hash of a case covers everything that changes its result (problem reference, fixed
settings, parameters, start, seed, iteration limit) and nothing else, so a spec can be
extended (more grid values, more starts) and rerun against the same store: only the new
cases are solved.  Random and Latin-hypercube samples come from a SHA-256 counter
generator rather than NumPy, so they are identical on every machine and version.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import tomllib
from pathlib import Path
from typing import Any

from flapopt.errors import InputError

__all__ = ["Case", "BatchSpec", "RunOptions", "load_spec", "parse_spec", "case_hash", "canonical_json",
           "parameter_rules", "check_value", "describe_rule", "check_seconds", "PARAMETER_TYPES"]

_TOP_KEYS = {"problem", "name", "description", "starts", "seed", "max_iter", "fixed", "params", "sweep", "run"}
_RUN_KEYS = {"time_limit_s", "build_time_limit_s", "retries", "lease_s"}
_METHODS = ("grid", "list", "random", "lhs")


@dataclasses.dataclass(frozen=True)
class RunOptions:
    """Execution settings that do not change results (and so not the case hashes).

    Attributes
    ----------
    time_limit_s : float or None
        Wall-clock limit of one solve; the runner kills the worker that exceeds it.
        None: the problem's ``default_time_limit_s``, else the runner's default.
    build_time_limit_s : float
        Wall-clock limit of building the problem once in a worker.
    retries : int
        How many times a case whose worker died is retried before it is recorded as
        ``"crashed"``.
    lease_s : float
        How long a runner's claim on a case lasts without renewal (renewed every
        ``lease_s / 3`` while the case runs); a case of a runner that died is taken over
        after this long (at once if the runner was on this machine).
    """

    time_limit_s: float | None = None
    build_time_limit_s: float = 600.0
    retries: int = 2
    lease_s: float = 60.0


@dataclasses.dataclass(frozen=True)
class Case:
    """One solve of a batch.

    Attributes
    ----------
    hash : str
        Stable content hash (20 hex digits) of the inputs below.
    params : dict
        Solve parameters (constant ``[params]`` merged with the sweep point).
    start : int
        Index of the start (0 .. starts-1).
    seed : int
        Seed the problem uses to sample its initial guess.
    point : int
        Index of the sweep point the case belongs to.
    """

    hash: str
    params: dict
    start: int
    seed: int
    point: int

    def inputs(self, spec: BatchSpec) -> dict:
        """Return the JSON-serialisable inputs recorded in the store for this case."""
        return {
            "problem": spec.problem,
            "fixed": spec.fixed,
            "params": self.params,
            "start": self.start,
            "seed": self.seed,
            "max_iter": spec.max_iter,
        }


@dataclasses.dataclass(frozen=True)
class BatchSpec:
    """A parsed batch specification (see the module docstring for the TOML format).

    Attributes
    ----------
    problem : str
        Problem reference as written in the spec (part of the case hashes).
    base_dir : pathlib.Path
        Directory of the spec file; script references are resolved against it first.
    fixed : dict
        Keyword arguments of the problem factory.
    params : dict
        Constant solve parameters.
    sweep : dict
        The raw ``[sweep]`` table.
    starts, seed : int
        Starts per sweep point and their base seed.
    max_iter : int or None
        Iteration limit passed to every solve.
    run : RunOptions
        Execution settings.
    name : str
        Human-readable name.
    """

    problem: str
    base_dir: Path
    fixed: dict
    params: dict
    sweep: dict
    starts: int = 1
    seed: int = 0
    max_iter: int | None = None
    run: RunOptions = RunOptions()
    name: str = ""

    def points(self) -> list[dict]:
        """Expand the sweep into its points (dicts of parameter values), in spec order."""
        return _expand_sweep(self.sweep, self.seed)

    def swept_parameters(self) -> list[str]:
        """Return the names of the parameters the sweep varies."""
        names: list[str] = []
        for point in self.points():
            names.extend(k for k in point if k not in names)
        return names

    def cases(self) -> list[Case]:
        """Expand the spec into its cases: every sweep point times every start."""
        out = []
        seen = set()
        for i, point in enumerate(self.points()):
            params = {**self.params, **point}
            for start in range(self.starts):
                seed = start_seed(self.seed, start)
                h = case_hash(self.problem, self.fixed, params, start, seed, self.max_iter)
                if h in seen:  # duplicate sweep points collapse onto one case
                    continue
                seen.add(h)
                out.append(Case(hash=h, params=params, start=start, seed=seed, point=i))
        return out


def canonical_json(obj: Any) -> str:
    """Serialise ``obj`` to canonical JSON (sorted keys, no spaces) for hashing."""
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), ensure_ascii=True, allow_nan=False)


def case_hash(problem: str, fixed: dict, params: dict, start: int, seed: int, max_iter: int | None) -> str:
    """Return the stable content hash of one case (20 hexadecimal digits).

    Parameters
    ----------
    problem : str
        Problem reference as written in the spec.
    fixed, params : dict
        Factory settings and solve parameters.
    start, seed : int
        Start index and its seed.
    max_iter : int or None
        Iteration limit.

    Returns
    -------
    str
        The first 20 hex digits of the SHA-256 of the canonical JSON of the inputs.
    """
    payload = {"v": 1, "problem": problem, "fixed": fixed, "params": params, "start": start,
               "seed": seed, "max_iter": max_iter}
    return hashlib.sha256(canonical_json(payload).encode()).hexdigest()[:20]


def start_seed(base_seed: int, start: int) -> int:
    """Return the seed of start ``start``: the same for every sweep point of a spec."""
    return int(hashlib.sha256(f"start:{base_seed}:{start}".encode()).hexdigest()[:8], 16)


def _uniform(seed: int, *tags) -> float:
    """A reproducible uniform number in [0, 1) from SHA-256 of ``seed`` and ``tags``."""
    digest = hashlib.sha256(canonical_json([seed, *tags]).encode()).digest()
    return int.from_bytes(digest[:8], "big") / 2.0**64


def _tidy(value: float) -> float:
    """Round to 12 significant digits so sampled values print and hash cleanly."""
    return float(f"{value:.12g}")


def load_spec(path: str | Path) -> BatchSpec:
    """Read and validate a batch spec from a TOML file.

    Parameters
    ----------
    path : str or pathlib.Path
        The spec file.

    Returns
    -------
    BatchSpec

    Raises
    ------
    flapopt.errors.InputError
        If the file is missing, is not valid TOML or does not describe a valid batch.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise InputError(f"cannot read spec {str(path)!r}: {exc.strerror or exc}") from exc
    except UnicodeDecodeError as exc:
        raise InputError(f"spec {str(path)!r} is not UTF-8 text (byte {exc.object[exc.start]:#04x} at offset "
                         f"{exc.start}); TOML files must be UTF-8") from exc
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"malformed TOML in {str(path)!r}: {exc}") from exc
    return parse_spec(data, base_dir=path.resolve().parent)


def parse_spec(data: dict, *, base_dir: str | Path = ".") -> BatchSpec:
    """Validate a spec given as a dict (the parsed TOML) and return a :class:`BatchSpec`.

    Parameters
    ----------
    data : dict
        The spec tables.
    base_dir : str or pathlib.Path
        Directory against which a script reference is resolved first.

    Returns
    -------
    BatchSpec

    Raises
    ------
    flapopt.errors.InputError
        On a missing problem, unknown keys, bad types or an empty sweep.
    """
    unknown = sorted(set(data) - _TOP_KEYS)
    if unknown:
        raise InputError(f"unknown spec key(s) {', '.join(unknown)}; allowed: {', '.join(sorted(_TOP_KEYS))}")
    problem = data.get("problem")
    if not isinstance(problem, str) or not problem.strip():
        raise InputError("spec must name the problem: problem = \"problems/script.py\" or \"package.module:factory\"")
    fixed = _table(data, "fixed")
    params = _table(data, "params")
    starts = _int(data, "starts", 1, minimum=1)
    seed = _int(data, "seed", 0, minimum=0)
    max_iter = data.get("max_iter")
    if max_iter is not None:
        max_iter = _int(data, "max_iter", None, minimum=1)
    run = _run_options(_table(data, "run"))
    sweep = data.get("sweep")
    if not isinstance(sweep, dict):
        raise InputError("spec has no [sweep] table; give at least one sweep point (see docs/batch.md)")
    for where, table in (("fixed", fixed), ("params", params)):
        try:
            canonical_json(table)
        except (TypeError, ValueError) as exc:
            raise InputError(f"[{where}] must hold finite numbers, strings, booleans, lists or tables: {exc}") from exc
    spec = BatchSpec(problem=problem.strip(), base_dir=Path(base_dir), fixed=fixed, params=params, sweep=sweep,
                     starts=starts, seed=seed, max_iter=max_iter, run=run, name=str(data.get("name", "")))
    points = spec.points()  # validates the sweep
    if not points:
        raise InputError("sweep is empty: it expands to 0 points")
    return spec


def _table(data: dict, key: str) -> dict:
    value = data.get(key, {})
    if not isinstance(value, dict):
        raise InputError(f"[{key}] must be a table, got {type(value).__name__}")
    return dict(value)


def _int(data: dict, key: str, default, *, minimum: int):
    value = data.get(key, default)
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise InputError(f"{key} must be an integer >= {minimum}, got {value!r}")
    return value


def _run_options(run: dict) -> RunOptions:
    unknown = sorted(set(run) - _RUN_KEYS)
    if unknown:
        raise InputError(f"unknown [run] key(s) {', '.join(unknown)}; allowed: {', '.join(sorted(_RUN_KEYS))}")
    limit = run.get("time_limit_s")
    if limit is not None:
        limit = check_seconds("[run] time_limit_s", limit)
    build = check_seconds("[run] build_time_limit_s", run.get("build_time_limit_s", 600.0))
    lease = check_seconds("[run] lease_s", run.get("lease_s", 60.0), minimum=1.0)
    retries = _int(run, "retries", 2, minimum=0)
    return RunOptions(time_limit_s=limit, build_time_limit_s=build, retries=retries, lease_s=lease)


def check_seconds(name: str, value, *, minimum: float = 0.0) -> float:
    """Return ``value`` as float if it is a finite number of seconds > 0 (>= ``minimum`` if given).

    Raises
    ------
    flapopt.errors.InputError
        Naming ``name``, the value and what is allowed.
    """
    ok = (not isinstance(value, bool) and isinstance(value, int | float) and math.isfinite(value)
          and (value >= minimum if minimum > 0 else value > 0))
    if not ok:
        bound = f">= {minimum:g}" if minimum > 0 else "> 0"
        raise InputError(f"{name} must be a finite number of seconds {bound}, got {value!r}")
    return float(value)


def _expand_sweep(sweep: dict, base_seed: int) -> list[dict]:
    method = sweep.get("method", "list" if "cases" in sweep else "grid")
    if method not in _METHODS:
        raise InputError(f"sweep method must be one of {', '.join(_METHODS)}; got {method!r}")
    allowed = {"method", "parameters"} | ({"cases"} if method == "list" else set()) | (
        {"samples", "seed"} if method in ("random", "lhs") else set())
    unknown = sorted(set(sweep) - allowed)
    if unknown:
        raise InputError(f"unknown [sweep] key(s) {', '.join(unknown)} for method {method!r}; "
                         f"allowed: {', '.join(sorted(allowed))}")
    if method == "list":
        cases = sweep.get("cases")
        if not isinstance(cases, list) or not all(isinstance(c, dict) for c in cases):
            raise InputError("a list sweep needs [[sweep.cases]] tables of parameter values")
        if "parameters" in sweep:
            raise InputError("a list sweep takes [[sweep.cases]], not [sweep.parameters]")
        for c in cases:
            _check_json("sweep.cases", c)
        return [dict(c) for c in cases]
    parameters = sweep.get("parameters")
    if not isinstance(parameters, dict) or not parameters:
        raise InputError(f"sweep is empty: a {method} sweep needs a non-empty [sweep.parameters] table")
    if method == "grid":
        axes = {name: _grid_axis(name, spec) for name, spec in parameters.items()}
        points: list[dict] = [{}]
        for name, values in axes.items():
            points = [{**p, name: v} for p in points for v in values]
        return points
    samples = sweep.get("samples")
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
        raise InputError(f"sweep is empty or invalid: {method} sweep needs samples = integer >= 1, got {samples!r}")
    seed = sweep.get("seed", base_seed)
    if isinstance(seed, bool) or not isinstance(seed, int):
        raise InputError(f"sweep seed must be an integer, got {seed!r}")
    ranges = {name: _range(name, spec) for name, spec in parameters.items()}
    points = [{} for _ in range(samples)]
    for name, (lo, hi, log) in ranges.items():
        if method == "random":
            us = [_uniform(seed, "random", name, i) for i in range(samples)]
        else:  # Latin hypercube: one sample per stratum, strata shuffled per parameter
            order = sorted(range(samples), key=lambda i, n=name: _uniform(seed, "perm", n, i))
            us = [(order[i] + _uniform(seed, "lhs", name, i)) / samples for i in range(samples)]
        for p, u in zip(points, us, strict=True):
            p[name] = _tidy(math.exp(math.log(lo) + u * (math.log(hi) - math.log(lo))) if log else lo + u * (hi - lo))
    return points


def _grid_axis(name: str, spec) -> list:
    if isinstance(spec, list):
        if not spec:
            raise InputError(f"sweep is empty: grid parameter {name!r} has no values")
        _check_json(f"sweep.parameters.{name}", spec)
        return list(spec)
    if isinstance(spec, dict):
        unknown = sorted(set(spec) - {"low", "high", "num", "log"})
        if unknown:
            raise InputError(f"grid parameter {name!r}: unknown key(s) {', '.join(unknown)}; use low, high, num, log")
        lo, hi, log = _range(name, {k: v for k, v in spec.items() if k != "num"})
        num = spec.get("num")
        if isinstance(num, bool) or not isinstance(num, int) or num < 1:
            raise InputError(f"grid parameter {name!r}: num must be an integer >= 1, got {num!r}")
        if num == 1:
            return [_tidy(lo)]
        if log:
            return [_tidy(math.exp(math.log(lo) + (math.log(hi) - math.log(lo)) * i / (num - 1))) for i in range(num)]
        return [_tidy(lo + (hi - lo) * i / (num - 1)) for i in range(num)]
    return [spec] if _check_json(f"sweep.parameters.{name}", spec) else []


def _range(name: str, spec) -> tuple[float, float, bool]:
    if not isinstance(spec, dict) or "low" not in spec or "high" not in spec:
        raise InputError(f"sweep parameter {name!r} must be {{low = ..., high = ..., log = false}}, got {spec!r}")
    unknown = sorted(set(spec) - {"low", "high", "log"})
    if unknown:
        raise InputError(f"sweep parameter {name!r}: unknown key(s) {', '.join(unknown)}; use low, high, log")
    lo, hi, log = spec["low"], spec["high"], spec.get("log", False)
    for v in (lo, hi):
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise InputError(f"sweep parameter {name!r}: low and high must be finite numbers, got {spec!r}")
    if not lo <= hi:
        raise InputError(f"sweep parameter {name!r}: low must be <= high, got {spec!r}")
    if not isinstance(log, bool):
        raise InputError(f"sweep parameter {name!r}: log must be true or false, got {log!r}")
    if log and lo <= 0:
        raise InputError(f"sweep parameter {name!r}: a log range needs low > 0, got {spec!r}")
    return float(lo), float(hi), log


def _check_json(where: str, value) -> bool:
    try:
        canonical_json(value)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{where} must hold finite numbers, strings, booleans or lists: {exc}") from exc
    return True


# -- parameter values ---------------------------------------------------------------------------
#: Types a problem may declare in ``parameter_info`` (see :func:`parameter_rules`).
PARAMETER_TYPES = ("number", "integer", "string", "boolean", "list", "table", "any")
_RULE_KEYS = {"type", "gt", "ge", "lt", "le", "choices", "doc", "unit"}


def _type_of(default) -> str:
    if isinstance(default, bool):
        return "boolean"
    if isinstance(default, int):
        return "integer"
    if isinstance(default, float):
        return "number"
    if isinstance(default, str):
        return "string"
    if isinstance(default, list | tuple):
        return "list"
    if isinstance(default, dict):
        return "table"
    return "any"  # None or an object: only a declared rule can say what is allowed


def parameter_rules(defaults: dict, info=None, *, problem: str = "problem") -> dict[str, dict]:
    """Combine the type implied by each default with the problem's declared ``parameter_info``.

    Parameters
    ----------
    defaults : dict
        The problem's ``parameters`` (name -> default).
    info : dict, optional
        The problem's ``parameter_info``: name -> rule with any of ``type`` (one of
        :data:`PARAMETER_TYPES`), ``gt``, ``ge``, ``lt``, ``le`` (bounds of a number),
        ``choices`` (list of allowed values), ``doc`` and ``unit`` (text for messages).
    problem : str
        The problem reference, for messages.

    Returns
    -------
    dict
        name -> rule (with ``type`` always set).

    Raises
    ------
    flapopt.errors.InputError
        If ``parameter_info`` is malformed or names an unknown parameter.
    """
    where = f"problem {problem!r}: parameter_info"
    info = {} if info is None else info
    if not isinstance(info, dict):
        raise InputError(f"{where} must be a dict name -> rule, got {type(info).__name__}")
    unknown = sorted(set(info) - set(defaults))
    if unknown:
        raise InputError(f"{where} names unknown parameter(s) {', '.join(unknown)}; parameters: "
                         f"{', '.join(sorted(defaults)) or '(none)'}")
    rules = {}
    for name, default in defaults.items():
        declared = info.get(name) or {}
        if not isinstance(declared, dict) or set(declared) - _RULE_KEYS:
            raise InputError(f"{where}[{name!r}] must be a dict with keys among {', '.join(sorted(_RULE_KEYS))}, "
                             f"got {declared!r}")
        rule = {"type": _type_of(default), **declared}
        if rule["type"] not in PARAMETER_TYPES:
            raise InputError(f"{where}[{name!r}] type must be one of {', '.join(PARAMETER_TYPES)}, "
                             f"got {rule['type']!r}")
        for key in ("gt", "ge", "lt", "le"):
            bound = rule.get(key)
            if bound is not None and (isinstance(bound, bool) or not isinstance(bound, int | float)):
                raise InputError(f"{where}[{name!r}] {key} must be a number, got {bound!r}")
        if "choices" in rule and not isinstance(rule["choices"], list | tuple):
            raise InputError(f"{where}[{name!r}] choices must be a list, got {rule['choices']!r}")
        rules[name] = rule
    return rules


def describe_rule(rule: dict) -> str:
    """Say in words what a rule allows, e.g. ``"a finite number > 0 and <= 500"``."""
    kind = rule.get("type", "any")
    text = {"number": "a finite number", "integer": "an integer", "string": "a string", "boolean": "true or false",
            "list": "a list", "table": "a table", "any": "any value"}.get(kind, kind)
    bounds = [f"{op} {rule[key]:g}" for key, op in (("gt", ">"), ("ge", ">="), ("lt", "<"), ("le", "<="))
              if rule.get(key) is not None]
    if bounds:
        text += " " + " and ".join(bounds)
    if "choices" in rule:
        text = "one of " + ", ".join(repr(c) for c in rule["choices"])
    if rule.get("unit"):
        text += f" ({rule['unit']})"
    return text


def check_value(value, rule: dict) -> bool:
    """Return True if ``value`` satisfies ``rule`` (see :func:`parameter_rules`)."""
    kind = rule.get("type", "any")
    if kind in ("number", "integer"):
        if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
            return False
        if kind == "integer" and not isinstance(value, int):
            return False
        for key, ok in (("gt", lambda b: value > b), ("ge", lambda b: value >= b), ("lt", lambda b: value < b),
                        ("le", lambda b: value <= b)):
            if rule.get(key) is not None and not ok(rule[key]):
                return False
    elif kind == "string" and not isinstance(value, str):
        return False
    elif kind == "boolean" and not isinstance(value, bool):
        return False
    elif kind == "list" and not isinstance(value, list):
        return False
    elif kind == "table" and not isinstance(value, dict):
        return False
    return "choices" not in rule or value in list(rule["choices"])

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

Sizes are bounded before anything is expanded (:data:`MAX_CASES`, :data:`MAX_POINTS`,
:data:`MAX_AXIS_VALUES`, :data:`MAX_SAMPLES`), and every duration lies between
:data:`MIN_TIME_LIMIT_S` (or :data:`MIN_LEASE_S`) and :data:`MAX_SECONDS`: a spec above a
limit is refused with the size it asked for, in arithmetic on the spec, so that neither a run
nor a ``--dry-run`` starts on it.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import math
from pathlib import Path
from typing import Any

from flapopt.batch.rules import PARAMETER_TYPES, check_value, describe_rule, fixed_rules, parameter_rules
from flapopt.errors import InputError
from flapopt.inputs import load_toml

__all__ = ["Case", "BatchSpec", "RunOptions", "load_spec", "parse_spec", "case_hash", "canonical_json",
           "parameter_rules", "fixed_rules", "check_value", "describe_rule", "check_seconds", "time_limit",
           "PARAMETER_TYPES", "MAX_CASES", "MAX_POINTS", "MAX_AXIS_VALUES", "MAX_SAMPLES", "MIN_TIME_LIMIT_S",
           "MIN_LEASE_S", "MAX_SECONDS"]

MAX_CASES = 1_000_000
"""Most cases (sweep points × starts) one spec may have.  A case is one row of the store (~1 kB) and
one hash to compute before the run; 10⁶ cases take seconds to expand and a GB to store.  Split a larger
study into several specs (on one store if you like)."""

MAX_POINTS = 1_000_000
"""Most sweep points a spec may write: the product of a grid's axes, or the tables of a list sweep."""

MAX_AXIS_VALUES = 100_000
"""Most values of one grid axis (``num`` of a range, or the length of a list of values)."""

MAX_SAMPLES = 1_000_000
"""Most ``samples`` of a random or Latin-hypercube sweep."""

MIN_TIME_LIMIT_S = 1.0
"""Shortest per-solve or build time limit (s) accepted: starting a worker alone takes a good part of a
second, so a shorter limit records every case as ``timeout`` for good (failed cases are not rerun)."""

MIN_LEASE_S = 1.0
"""Shortest lease (s): leases are renewed every ``lease_s / 3``."""

MAX_SECONDS = 1e7
"""Longest duration (s, about 116 days) accepted for a time limit or lease: "no limit" in practice, and
far below the largest timeout the operating system's waits take (a larger one would overflow them)."""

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

    @functools.cached_property
    def _plan(self) -> dict:
        return _sweep_plan(self.sweep, self.seed)

    def points(self) -> list[dict]:
        """Expand the sweep into its points (dicts of parameter values), in spec order."""
        return _expand(self._plan)

    def swept_parameters(self) -> list[str]:
        """Return the names of the parameters the sweep varies (without expanding the sweep)."""
        plan = self._plan
        if plan["method"] != "list":
            return [name for name, *_ in plan["axes"]]
        names: list[str] = []
        for point in plan["cases"]:
            names.extend(k for k in point if k not in names)
        return names

    def size(self) -> dict:
        """Count points and cases by arithmetic on the spec, without expanding the sweep.

        Returns
        -------
        dict
            ``points``: sweep points as written (grid product, list tables, samples);
            ``cases``: distinct cases, i.e. distinct parameter sets × ``starts`` (a repeated
            point collapses onto one case, as in :meth:`cases`).  Exact for grid and list
            sweeps; for sampled sweeps every sample counts as distinct unless all ranges are
            single values (two samples of 12 significant digits that coincide in every
            parameter would make the expanded spec one case smaller).
        """
        return _size(self._plan, self.params, self.starts)

    def iter_cases(self):
        """Yield the cases in spec order (see :meth:`cases`), one at a time."""
        seen = set()
        for i, point in enumerate(self.points()):
            params = {**self.params, **point}
            for start in range(self.starts):
                seed = start_seed(self.seed, start)
                h = case_hash(self.problem, self.fixed, params, start, seed, self.max_iter)
                if h in seen:  # duplicate sweep points collapse onto one case
                    continue
                seen.add(h)
                yield Case(hash=h, params=params, start=start, seed=seed, point=i)

    def cases(self) -> list[Case]:
        """Expand the spec into its cases: every sweep point times every start."""
        return list(self.iter_cases())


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

    The file is read by :func:`flapopt.inputs.load_toml`: a regular file only (a FIFO or a
    device is refused without reading it), UTF-8 (a byte-order mark is dropped), brackets
    nested at most :data:`flapopt.inputs.MAX_NESTING` deep, duplicate keys reported as such.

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
        If the file is missing or unreadable, is not valid TOML or does not describe a valid
        batch; the message names the file or the spec field.
    """
    data = load_toml("spec", path)  # before Path(): Path("") would silently be the current folder
    return parse_spec(data, base_dir=Path(path).resolve().parent)


def parse_spec(data: dict, *, base_dir: str | Path = ".") -> BatchSpec:
    """Validate a spec given as a dict (the parsed TOML) and return a :class:`BatchSpec`.

    Checks the type of every field, the sweep's structure and the sizes against the limits
    (:data:`MAX_CASES`, :data:`MAX_POINTS`, :data:`MAX_AXIS_VALUES`, :data:`MAX_SAMPLES`)
    by arithmetic, without expanding the sweep.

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
        On a missing problem, unknown keys, bad types, an empty sweep or a size above a
        limit; the message names the spec field.
    """
    if not isinstance(data, dict):
        raise InputError(f"a spec must be a table of fields, got {_kind(data)}")
    unknown = sorted(set(data) - _TOP_KEYS)
    if unknown:
        raise InputError(f"unknown spec key(s) {', '.join(unknown)}; allowed: {', '.join(sorted(_TOP_KEYS))}")
    problem = data.get("problem")
    if not isinstance(problem, str) or not problem.strip():
        got = "" if problem is None else f", got {_kind(problem)} {problem!r}"
        raise InputError("spec must name the problem: problem = \"problems/script.py\" or \"package.module:factory\""
                         + got)
    for key in ("name", "description"):
        if key in data and not isinstance(data[key], str):
            raise InputError(f"spec field {key} must be a string, got {_kind(data[key])} {data[key]!r}")
    fixed = _table(data, "fixed")
    params = _table(data, "params")
    starts = _int(data, "starts", 1, minimum=1)
    seed = _int(data, "seed", 0, minimum=0)
    max_iter = data.get("max_iter")
    if max_iter is not None:
        max_iter = _int(data, "max_iter", None, minimum=1)
    run = _run_options(_table(data, "run"))
    sweep = data.get("sweep")
    if sweep is None:
        raise InputError("spec has no [sweep] table; give at least one sweep point (see docs/batch.md)")
    if not isinstance(sweep, dict):
        raise InputError(f"[sweep] must be a table, got {_kind(sweep)}")
    for where, table in (("fixed", fixed), ("params", params)):
        try:
            canonical_json(table)
        except (TypeError, ValueError) as exc:
            raise InputError(f"[{where}] must hold finite numbers, strings, booleans, lists or tables: {exc}") from exc
    spec = BatchSpec(problem=problem.strip(), base_dir=Path(base_dir), fixed=fixed, params=params, sweep=sweep,
                     starts=starts, seed=seed, max_iter=max_iter, run=run, name=data.get("name", ""))
    size = spec.size()  # validates the sweep and its size, by arithmetic
    if size["points"] == 0:
        raise InputError("sweep is empty: it expands to 0 points")
    cases = size["points"] * starts
    if cases > MAX_CASES:
        raise InputError(f"starts = {starts} x {size['points']} sweep point(s) = {cases} cases; a spec is limited "
                         f"to {MAX_CASES} cases (flapopt.batch.spec.MAX_CASES): split it into several specs")
    return spec


def _kind(value) -> str:
    """The TOML name of a value's type, for messages."""
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, int):
        return "an integer"
    if isinstance(value, float):
        return "a float"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, list):
        return "an array"
    if isinstance(value, dict):
        return "a table"
    return f"a {type(value).__name__}"


def _table(data: dict, key: str) -> dict:
    value = data.get(key, {})
    if not isinstance(value, dict):
        raise InputError(f"[{key}] must be a table, got {_kind(value)} {value!r}")
    return dict(value)


def _int(data: dict, key: str, default, *, minimum: int, where: str = ""):
    value = data.get(key, default)
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise InputError(f"{where}{key} must be an integer >= {minimum}, got {value!r}")
    return value


def _run_options(run: dict) -> RunOptions:
    unknown = sorted(set(run) - _RUN_KEYS)
    if unknown:
        raise InputError(f"unknown [run] key(s) {', '.join(unknown)}; allowed: {', '.join(sorted(_RUN_KEYS))}")
    limit = run.get("time_limit_s")
    if limit is not None:
        limit = time_limit("[run] time_limit_s", limit)
    build = time_limit("[run] build_time_limit_s", run.get("build_time_limit_s", 600.0))
    lease = check_seconds("[run] lease_s", run.get("lease_s", 60.0), minimum=MIN_LEASE_S, limit="MIN_LEASE_S")
    retries = _int(run, "retries", 2, minimum=0, where="[run] ")
    return RunOptions(time_limit_s=limit, build_time_limit_s=build, retries=retries, lease_s=lease)


def time_limit(name: str, value) -> float:
    """``value`` as a time limit in seconds: finite, in [:data:`MIN_TIME_LIMIT_S`, :data:`MAX_SECONDS`]."""
    return check_seconds(name, value, minimum=MIN_TIME_LIMIT_S, limit="MIN_TIME_LIMIT_S")


def check_seconds(name: str, value, *, minimum: float = 0.0, limit: str = "", maximum: float = MAX_SECONDS) -> float:
    """Return ``value`` as float if it is a finite number of seconds > 0, >= ``minimum``, <= ``maximum``.

    Parameters
    ----------
    name : str
        The option or spec field, for the message.
    value
        What was given.
    minimum : float
        Smallest value allowed (0: any value > 0).
    limit : str
        ``"MIN_TIME_LIMIT_S"`` or ``"MIN_LEASE_S"``: the named limit ``minimum`` is, for the message.
    maximum : float
        Largest value allowed.

    Raises
    ------
    flapopt.errors.InputError
        Naming ``name``, the value and what is allowed.
    """
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value) or value <= 0:
        raise InputError(f"{name} must be a finite number of seconds > 0, got {value!r}")
    if value < minimum:
        why = {"MIN_TIME_LIMIT_S": ": starting a worker takes about that long, so every case would end as a "
                                   "timeout",
               "MIN_LEASE_S": ": leases are renewed every lease_s / 3"}.get(limit, "")
        named = f" (flapopt.batch.spec.{limit})" if limit else ""
        raise InputError(f"{name} = {value!r} s is below the minimum of {minimum:g} s{named}{why}")
    if value > maximum:
        named = " (flapopt.batch.spec.MAX_SECONDS)" if maximum == MAX_SECONDS else ""
        raise InputError(f"{name} = {value!r} s is above the maximum of {maximum:g} s{named}")
    return float(value)


# -- sweeps: checked and counted from the spec, expanded only when the cases are needed ---------------
def _sweep_plan(sweep: dict, base_seed: int) -> dict:
    """Check a ``[sweep]`` table and normalise it, without expanding products or samples.

    Returns ``{"method": "list", "cases": [...]}``, ``{"method": "grid", "axes": [(name, values)]}``
    or ``{"method": "random" | "lhs", "samples": n, "seed": s, "axes": [(name, lo, hi, log)]}``.
    """
    method = sweep.get("method", "list" if "cases" in sweep else "grid")
    if method not in _METHODS:
        raise InputError(f"sweep method ([sweep] method) must be one of {', '.join(_METHODS)}; got {method!r}")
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
        if len(cases) > MAX_POINTS:
            raise InputError(f"[[sweep.cases]]: {len(cases)} tables; a sweep is limited to {MAX_POINTS} points "
                             "(flapopt.batch.spec.MAX_POINTS)")
        for i, c in enumerate(cases, 1):
            _check_json(f"[[sweep.cases]] table {i}", c)
        return {"method": "list", "cases": [dict(c) for c in cases]}
    parameters = sweep.get("parameters")
    if parameters is not None and not isinstance(parameters, dict):
        raise InputError(f"[sweep.parameters] must be a table, got {_kind(parameters)}")
    if not parameters:
        raise InputError(f"sweep is empty: a {method} sweep needs a non-empty [sweep.parameters] table")
    if method == "grid":
        axes = [(name, _grid_axis(name, spec)) for name, spec in parameters.items()]
        points = math.prod(len(values) for _, values in axes)
        if points > MAX_POINTS:
            shape = " x ".join(str(len(values)) for _, values in axes)
            raise InputError(f"[sweep.parameters]: a grid of {shape} values is {points} points; a sweep is "
                             f"limited to {MAX_POINTS} points (flapopt.batch.spec.MAX_POINTS)")
        return {"method": "grid", "axes": axes}
    samples = sweep.get("samples")
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
        raise InputError(f"sweep is empty or invalid: [sweep] samples must be an integer >= 1 for a {method} "
                         f"sweep, got {samples!r}")
    if samples > MAX_SAMPLES:
        raise InputError(f"[sweep] samples = {samples} is above the limit of {MAX_SAMPLES} samples "
                         "(flapopt.batch.spec.MAX_SAMPLES)")
    seed = sweep.get("seed", base_seed)
    if isinstance(seed, bool) or not isinstance(seed, int):
        raise InputError(f"[sweep] seed must be an integer, got {seed!r}")
    axes = [(name, *_range(name, spec)) for name, spec in parameters.items()]
    return {"method": method, "samples": samples, "seed": seed, "axes": axes}


def _size(plan: dict, params: dict, starts: int) -> dict:
    method = plan["method"]
    if method == "list":
        points = len(plan["cases"])
        distinct = len({canonical_json({**params, **c}) for c in plan["cases"]})
    elif method == "grid":
        points = math.prod(len(values) for _, values in plan["axes"])
        distinct = math.prod(len({canonical_json(v) for v in values}) for _, values in plan["axes"])
    else:
        points = plan["samples"]
        distinct = 1 if all(lo == hi for _, lo, hi, _ in plan["axes"]) else points
    return {"points": points, "cases": distinct * starts}


def _expand(plan: dict) -> list[dict]:
    method = plan["method"]
    if method == "list":
        return [dict(c) for c in plan["cases"]]
    if method == "grid":
        points: list[dict] = [{}]
        for name, values in plan["axes"]:
            points = [{**p, name: v} for p in points for v in values]
        return points
    samples, seed = plan["samples"], plan["seed"]
    points = [{} for _ in range(samples)]
    for name, lo, hi, log in plan["axes"]:
        if method == "random":
            us = [_uniform(seed, "random", name, i) for i in range(samples)]
        else:  # Latin hypercube: one sample per stratum, strata shuffled per parameter
            order = sorted(range(samples), key=lambda i, n=name: _uniform(seed, "perm", n, i))
            us = [(order[i] + _uniform(seed, "lhs", name, i)) / samples for i in range(samples)]
        for p, u in zip(points, us, strict=True):
            p[name] = _tidy(math.exp(math.log(lo) + u * (math.log(hi) - math.log(lo))) if log else lo + u * (hi - lo))
    return points


def _grid_axis(name: str, spec) -> list:
    where = f"[sweep.parameters] {name}"
    if isinstance(spec, list):
        if not spec:
            raise InputError(f"sweep is empty: grid parameter {name!r} ({where}) has no values")
        if len(spec) > MAX_AXIS_VALUES:
            raise InputError(f"{where}: {len(spec)} values; a grid axis is limited to {MAX_AXIS_VALUES} values "
                             "(flapopt.batch.spec.MAX_AXIS_VALUES)")
        _check_json(where, spec)
        return list(spec)
    if isinstance(spec, dict):
        unknown = sorted(set(spec) - {"low", "high", "num", "log"})
        if unknown:
            raise InputError(f"grid parameter {name!r} ({where}): unknown key(s) {', '.join(unknown)}; "
                             "use low, high, num, log")
        num = spec.get("num")
        if isinstance(num, bool) or not isinstance(num, int) or num < 1:
            raise InputError(f"grid parameter {name!r} ({where}): num must be an integer >= 1, got {num!r}")
        if num > MAX_AXIS_VALUES:
            raise InputError(f"{where}: num = {num} is above the limit of {MAX_AXIS_VALUES} values per range "
                             "(flapopt.batch.spec.MAX_AXIS_VALUES)")
        lo, hi, log = _range(name, {k: v for k, v in spec.items() if k != "num"})
        if num == 1:
            return [_tidy(lo)]
        if log:
            return [_tidy(math.exp(math.log(lo) + (math.log(hi) - math.log(lo)) * i / (num - 1))) for i in range(num)]
        return [_tidy(lo + (hi - lo) * i / (num - 1)) for i in range(num)]
    return [spec] if _check_json(where, spec) else []


def _range(name: str, spec) -> tuple[float, float, bool]:
    where = f"sweep parameter {name!r} ([sweep.parameters] {name})"
    if not isinstance(spec, dict) or "low" not in spec or "high" not in spec:
        raise InputError(f"{where} must be {{low = ..., high = ..., log = false}}, got {spec!r}")
    unknown = sorted(set(spec) - {"low", "high", "log"})
    if unknown:
        raise InputError(f"{where}: unknown key(s) {', '.join(unknown)}; use low, high, log")
    lo, hi, log = spec["low"], spec["high"], spec.get("log", False)
    for v in (lo, hi):
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise InputError(f"{where}: low and high must be finite numbers, got {spec!r}")
    if not lo <= hi:
        raise InputError(f"{where}: low must be <= high, got {spec!r}")
    if not isinstance(log, bool):
        raise InputError(f"{where}: log must be true or false, got {log!r}")
    if log and lo <= 0:
        raise InputError(f"{where}: a log range needs low > 0, got {spec!r}")
    return float(lo), float(hi), log


def _check_json(where: str, value) -> bool:
    try:
        canonical_json(value)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{where} must hold finite numbers, strings, booleans or lists: {exc}") from exc
    return True

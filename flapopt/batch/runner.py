"""The batch coordinator: validate a spec, claim cases, run them, record every case.

Before anything is solved or written, the runner checks the options, builds the problem
once in this process and checks every expanded case against it: parameter names,
generic types (a number where the default is a number, ...), the problem's declared
``parameter_info`` ranges and its ``validate(params)`` hook.  Bad input is an
:class:`~flapopt.errors.InputError` naming the value.

While it runs, the coordinator keeps a bounded number of cases in flight on the backend,
leases each case in the store before it is solved (so several runners on one store split
the work), records each outcome as one committed row, retries a case whose worker died up
to ``retries`` times (then records ``status="crashed"``), and records timeouts
(``"timeout"``) and exceptions raised by the problem (``"error"``) like any other result.
Every case has a finite wall-clock limit.  A store that is removed, replaced or full
stops the run with a :class:`~flapopt.batch.store.StoreError`; a failure of the
coordinator's own machinery with a :class:`BatchFault`; neither is recorded as a result.
Ctrl-C, SIGTERM and SIGHUP stop it with a :class:`BatchInterrupted` once the leases are
released, the workers killed and the store closed (:mod:`flapopt.batch.stopping`); a problem
whose code fails to import stops it before anything runs with a
:class:`~flapopt.batch.problem.ProblemLoadError`.
"""

from __future__ import annotations

import contextlib
import dataclasses
import itertools
import math
import signal
import statistics
import sys
import time
from collections import Counter, deque
from pathlib import Path

from flapopt.batch.problem import ProblemLoadError, build_problem, resolve_reference
from flapopt.batch.spec import (
    BatchSpec,
    canonical_json,
    check_seconds,
    check_value,
    describe_rule,
    load_spec,
    parameter_rules,
    time_limit,
)
from flapopt.batch.stopping import StopSignals
from flapopt.batch.store import LeaseKeeper, ResultsStore, StoreError, check_store_path, runner_id
from flapopt.errors import InputError
from flapopt.interrupts import Interrupted, signal_name

__all__ = ["BatchSummary", "BatchFault", "BatchInterrupted", "Prepared", "plan", "prepare", "run_batch",
           "check_problem", "check_cases", "format_summary", "DEFAULT_TIME_LIMIT_S"]

#: Per-solve wall-clock limit when neither the command line, the spec's ``[run]`` nor the
#: problem (``default_time_limit_s``) sets one: far above any solve of this library, so
#: it only ends solves that hang.
DEFAULT_TIME_LIMIT_S = 3600.0


class BatchFault(RuntimeError):
    """The coordinator's own machinery failed on a case (not the case): the run stops."""


class BatchInterrupted(Interrupted):
    """A batch stopped by Ctrl-C, SIGTERM or SIGHUP, after its clean-up.

    Attributes
    ----------
    signum : int
        The signal (exit status 128 + ``signum``, see :func:`flapopt.interrupts.exit_status`).
    kept : int or None
        Finished results of this spec's cases in the store (None: interrupted before the
        store was opened, so it is unchanged).
    total : int or None
        Cases in the spec.
    """

    def __init__(self, signum: int, *, kept: int | None = None, total: int | None = None) -> None:
        super().__init__(signum)
        self.kept, self.total = kept, total

    def __str__(self) -> str:
        name = signal_name(self.signum)
        if self.kept is None:
            return f"interrupted ({name}) before any case ran; the store was not changed; rerun to resume"
        of = f" (of {self.total} cases)" if self.total is not None else ""
        return f"interrupted ({name}); {self.kept} finished results kept{of}; rerun to resume"


@dataclasses.dataclass
class BatchSummary:
    """What a batch run did.

    Attributes
    ----------
    total : int
        Cases in the spec.
    skipped : int
        Cases already in the store before this run.
    ran : int
        Cases recorded by this run.
    statuses : dict
        Status -> count over the cases recorded by this run.
    succeeded, failed : int
        Cases of this run with ``success`` true / false.
    retried : int
        Re-submissions after a worker died.
    done_elsewhere : int
        Cases stored by other runners on the same store during this run.
    taken_over : int
        Cases this run claimed from an expired lease or a dead runner's lease.
    duplicates : int
        Cases this run solved but another runner had stored first (only after a lost
        lease; 0 normally).
    wall_time_s : float
        Wall-clock time of the run (backend start-up included).
    best_objective : float or None
        Lowest objective among the successful cases of this run.
    median_solve_s, median_overhead_s : float or None
        Median ``solve()`` call time in the worker and median coordinator-seen time
        minus that call time (dispatch, transfer, store).
    backend : str
        Description of the backend.
    time_limit_s : float
        Wall-clock limit of each solve.
    time_limit_source : str
        Where it came from (see :func:`prepare`).
    runner : str
        This run's lease-owner id.
    """

    total: int = 0
    skipped: int = 0
    ran: int = 0
    statuses: dict = dataclasses.field(default_factory=dict)
    succeeded: int = 0
    failed: int = 0
    retried: int = 0
    done_elsewhere: int = 0
    taken_over: int = 0
    duplicates: int = 0
    wall_time_s: float = 0.0
    best_objective: float | None = None
    median_solve_s: float | None = None
    median_overhead_s: float | None = None
    backend: str = ""
    time_limit_s: float = DEFAULT_TIME_LIMIT_S
    time_limit_source: str = ""
    runner: str = ""

    def to_dict(self) -> dict:
        """Return the summary as a JSON-serialisable dict."""
        return dataclasses.asdict(self)


@dataclasses.dataclass(frozen=True)
class Prepared:
    """A checked batch: what :func:`run_batch` and :func:`plan` work from.

    Attributes
    ----------
    resolved : dict
        The resolved problem reference.
    time_limit_s : float
        Per-solve wall-clock limit.
    time_limit_source : str
        ``"--time-limit-s"``, ``"[run] time_limit_s"``, ``"problem default_time_limit_s"``
        or ``"flapopt default"``.
    retries : int
        Retries of a case whose worker died.
    lease_s : float
        Lease duration.
    """

    resolved: dict
    time_limit_s: float
    time_limit_source: str
    retries: int
    lease_s: float


def _one_line(text) -> str:
    return " ".join(str(text).split())


def _build(spec: BatchSpec, resolved: dict):
    try:
        problem = build_problem(resolved, spec.fixed)
    except (InputError, ProblemLoadError):  # bad [fixed] setting / broken problem code: already one clear line
        raise
    except Exception as exc:  # noqa: BLE001 - anything the factory raises is bad input here
        raise InputError(f"cannot build problem {spec.problem!r} with [fixed] {spec.fixed}: "
                         f"{type(exc).__name__}: {_one_line(exc)}") from exc
    known = problem.parameters
    names = list(spec.params) + [n for n in spec.swept_parameters() if n not in spec.params]
    unknown = [n for n in names if n not in known]
    if unknown:
        raise InputError(f"unknown parameter(s) {', '.join(map(repr, unknown))} for problem {spec.problem!r}; "
                         f"known: {', '.join(sorted(known)) or '(none)'}")
    return problem


def check_problem(spec: BatchSpec) -> dict:
    """Build the problem once in this process and check every case of the spec against it.

    Parameters
    ----------
    spec : BatchSpec
        The batch.

    Returns
    -------
    dict
        The resolved problem reference (see :func:`flapopt.batch.problem.resolve_reference`).

    Raises
    ------
    flapopt.errors.InputError
        If the problem cannot be found or built, or the spec sets a parameter the
        problem does not have or a value it does not allow (see :func:`check_cases`).
    """
    return prepare(spec).resolved


def check_cases(spec: BatchSpec, problem) -> int:
    """Check the parameter values of every expanded case against the problem.

    Three checks, all before any solve: the generic type implied by each default (a
    finite number where the default is a float, an integer where it is an int, a string,
    a boolean, ...), the rules the problem declares in its optional ``parameter_info``
    (``type``, ``gt``/``ge``/``lt``/``le``, ``choices``), and its optional
    ``validate(params)`` hook, called once per distinct parameter set with the dict
    ``solve`` would get; it raises (``InputError`` or ``ValueError``) to refuse it.

    Parameters
    ----------
    spec : BatchSpec
        The batch.
    problem : object
        The built problem.

    Returns
    -------
    int
        Number of distinct parameter sets checked.

    Raises
    ------
    flapopt.errors.InputError
        Naming the first invalid value (where it is in the spec, what is allowed) and
        how many more there are.
    """
    rules = parameter_rules(problem.parameters, getattr(problem, "parameter_info", None), problem=spec.problem)
    hook = getattr(problem, "validate", None)
    if hook is not None and not callable(hook):
        raise InputError(f"problem {spec.problem!r}: validate must be a method validate(params), "
                         f"got {type(hook).__name__}")

    def bad(name, value) -> str | None:
        if check_value(value, rules[name]):
            return None
        return f"{name} = {value!r} is not allowed: it must be {describe_rule(rules[name])}"

    errors = [f"[params] {e}" for e in (bad(k, v) for k, v in spec.params.items()) if e]
    params_ok = not errors  # the hook only ever sees parameter sets whose every value is allowed
    points = spec.points()
    seen: set[str] = set()
    for i, point in enumerate(points, 1):
        params = {**spec.params, **point}
        key = canonical_json(params)
        if key in seen:
            continue
        seen.add(key)
        where = f"sweep point {i} of {len(points)}"
        wrong = [e for e in (bad(k, v) for k, v in point.items()) if e]
        if wrong:
            errors.append(f"{where}: {wrong[0]}")
        elif hook is not None and params_ok:
            try:
                hook(dict(params))
            except Exception as exc:  # noqa: BLE001 - the hook refuses by raising
                kind = "" if isinstance(exc, ValueError | TypeError) else f"{type(exc).__name__}: "
                errors.append(f"{where} ({', '.join(f'{k} = {v!r}' for k, v in point.items()) or 'no sweep values'})"
                              f": {kind}{_one_line(exc)}")
    if errors:
        more = f"; and {len(errors) - 1} more invalid value(s)" if len(errors) > 1 else ""
        raise InputError(f"invalid parameter value for problem {spec.problem!r}: {errors[0]}{more}")
    return len(seen)


def _check_options(time_limit_s, retries, max_cases, lease_s) -> None:
    if time_limit_s is not None:
        time_limit("--time-limit-s", time_limit_s)
    if retries is not None and (isinstance(retries, bool) or not isinstance(retries, int) or retries < 0):
        raise InputError(f"--retries must be an integer >= 0, got {retries!r}")
    if max_cases is not None and (isinstance(max_cases, bool) or not isinstance(max_cases, int) or max_cases < 1):
        raise InputError(f"--max-cases must be an integer >= 1, got {max_cases!r}")
    if lease_s is not None:
        check_seconds("lease_s", lease_s, minimum=1.0, limit="MIN_LEASE_S")


def prepare(spec: BatchSpec, *, validate: bool = True, time_limit_s: float | None = None,
            retries: int | None = None, max_cases: int | None = None, lease_s: float | None = None,
            workers: int | None = None, dask_local: int | None = None, scheduler: str | None = None) -> Prepared:
    """Check the options and the spec, and settle the limits, without solving or writing.

    The per-solve time limit is, in this order: ``time_limit_s`` (``--time-limit-s``),
    the spec's ``[run] time_limit_s``, the problem's ``default_time_limit_s`` attribute,
    :data:`DEFAULT_TIME_LIMIT_S`.

    Parameters
    ----------
    spec : BatchSpec
        The batch.
    validate : bool
        Build the problem here and check every case (:func:`check_cases`).
    time_limit_s, retries, max_cases, lease_s, workers, dask_local, scheduler
        The options of :func:`run_batch`.

    Returns
    -------
    Prepared

    Raises
    ------
    flapopt.errors.InputError
        On a bad option, problem or parameter value.
    """
    # imported here: flapopt.batch must not import the sandbox module that `python -m` runs
    from flapopt.batch.backends import check_backend_options

    _check_options(time_limit_s, retries, max_cases, lease_s)
    check_backend_options(workers=workers, dask_local=dask_local, scheduler=scheduler)
    resolved = resolve_reference(spec.problem, spec.base_dir)
    problem_limit = None
    if validate:
        problem = _build(spec, resolved)
        check_cases(spec, problem)
        declared = getattr(problem, "default_time_limit_s", None)
        if declared is not None:
            problem_limit = time_limit(f"problem {spec.problem!r}: default_time_limit_s", declared)
    for value, source in ((time_limit_s, "--time-limit-s"), (spec.run.time_limit_s, "[run] time_limit_s"),
                          (problem_limit, "problem default_time_limit_s"), (DEFAULT_TIME_LIMIT_S, "flapopt default")):
        if value is not None:
            limit, limit_source = float(value), source
            break
    return Prepared(resolved=resolved, time_limit_s=limit, time_limit_source=limit_source,
                    retries=spec.run.retries if retries is None else retries,
                    lease_s=float(lease_s) if lease_s is not None else spec.run.lease_s)


def plan(spec: BatchSpec, store: str | Path | None = None, **options) -> dict:
    """Check everything and describe what a run would do, without solving (``--dry-run``).

    Parameters
    ----------
    spec : BatchSpec
        The batch.
    store : str or pathlib.Path, optional
        A store to compare with; counts the cases that are already done and those that
        other runners hold leases on now.
    **options
        As for :func:`prepare`.

    Returns
    -------
    dict
        ``{"cases", "points", "starts", "parameters", "problem", "name", "done",
        "pending", "leased", "time_limit_s", "time_limit_source", "lease_s", "retries",
        "first_cases"}``.
    """
    prep = prepare(spec, **options)
    size = spec.size()  # arithmetic on the spec: a dry run never expands more than it must
    n_cases, done, leased = size["cases"], 0, 0
    if store is not None:
        check_store_path(store)
        if Path(store).is_file():
            with ResultsStore(store, readonly=True) as db:
                stored = db.done()
                live = {lease["case"] for lease in db.leases() if lease["live"]}
            n_cases = 0  # the hashes are needed anyway: count the cases exactly while comparing
            for c in spec.iter_cases():
                n_cases += 1
                done += c.hash in stored
                leased += c.hash in live and c.hash not in stored
    first = itertools.islice(spec.iter_cases(), 5)
    return {
        "cases": n_cases, "points": size["points"], "starts": spec.starts,
        "parameters": spec.swept_parameters(), "problem": spec.problem, "name": spec.name,
        "done": done, "pending": n_cases - done, "leased": leased,
        "time_limit_s": prep.time_limit_s, "time_limit_source": prep.time_limit_source, "lease_s": prep.lease_s,
        "retries": prep.retries,
        "first_cases": [{"case": c.hash, "params": c.params, "start": c.start, "seed": c.seed} for c in first],
    }


def _row(spec: BatchSpec, case, outcome: dict, attempts: int, status_override: str | None = None) -> dict:
    kind = outcome.get("kind")
    versions = outcome.get("versions") or {}
    row = {
        "case_hash": case.hash, "problem": spec.problem, "inputs": case.inputs(spec), "params": case.params,
        "start": case.start, "seed": case.seed, "attempts": attempts, "worker": outcome.get("worker"),
        "wall_time_s": outcome.get("wall_time_s"), "build_time_s": outcome.get("build_time_s"),
        "call_time_s": outcome.get("call_time_s"), "flapopt_version": versions.get("flapopt"),
        "casadi_version": versions.get("casadi"), "batch": spec.name or None, "error": outcome.get("error"),
    }
    if kind == "result" and "objective" in outcome:
        row.update(status=outcome["status"], success=outcome["success"], objective=outcome["objective"],
                   x=outcome["x"], outputs=outcome["outputs"], iterations=outcome["iterations"],
                   solve_time_s=outcome["solve_time_s"])
    else:
        status = status_override or (outcome.get("status") if kind == "result" else kind) or "error"
        row.update(status=status, success=False, objective=None, x=[], outputs={}, iterations=None,
                   solve_time_s=None)
    return row


def run_batch(spec: BatchSpec | str | Path, store: str | Path, *, backend=None, workers: int | None = None,
              dask_local: int | None = None, scheduler: str | None = None, time_limit_s: float | None = None,
              retries: int | None = None, progress: bool = True, validate: bool = True,
              max_cases: int | None = None, lease_s: float | None = None) -> BatchSummary:
    """Run the cases of a spec that are not yet in the store.

    Parameters
    ----------
    spec : BatchSpec or path
        The batch (a :class:`BatchSpec` or the path of a TOML spec).
    store : str or pathlib.Path
        The SQLite results store (created if missing).  Other runners may use the same
        store at the same time; each case is solved by one of them.
    backend : LocalBackend or DaskBackend, optional
        A backend to use (not closed afterwards).  Otherwise one is created from
        ``workers`` / ``dask_local`` / ``scheduler`` (default: a local pool with one
        worker per CPU) and closed at the end.
    workers, dask_local, scheduler
        Backend selection, as on the command line.
    time_limit_s : float, optional
        Per-solve limit; overrides ``[run] time_limit_s`` and the problem's default.
    retries : int, optional
        Retries of a case whose worker died; overrides ``[run] retries``.
    progress : bool
        Show a tqdm progress bar on stderr.
    validate : bool
        Build the problem once in this process to check the cases first.
    max_cases : int, optional
        Run at most this many pending cases (the rest stay pending for a resume).
    lease_s : float, optional
        Lease duration; overrides ``[run] lease_s``.

    Returns
    -------
    BatchSummary

    Raises
    ------
    flapopt.errors.InputError
        On bad input, before the store is created or anything is solved.
    flapopt.batch.store.StoreError
        If the store is removed, replaced, full or unwritable during the run (the cases
        stored before stay stored, unless the file itself is gone).
    BatchFault
        If the coordinator's dispatch fails.
    flapopt.batch.problem.ProblemLoadError
        If the problem's code fails to import (validate=True), before anything is written.
    BatchInterrupted
        On Ctrl-C, SIGTERM or SIGHUP (in the main thread), after the leases are released, the
        workers killed and the store closed; it counts the finished results kept.
    """
    t_start = time.perf_counter()
    stops = StopSignals()
    with stops.installed():
        try:
            summary = _run(spec, store, stops, backend=backend, workers=workers, dask_local=dask_local,
                           scheduler=scheduler, time_limit_s=time_limit_s, retries=retries, progress=progress,
                           validate=validate, max_cases=max_cases, lease_s=lease_s)
        except BatchInterrupted:
            raise
        except KeyboardInterrupt as exc:  # before the store was opened: it is unchanged
            raise BatchInterrupted(getattr(exc, "signum", signal.SIGINT)) from None
    summary.wall_time_s = time.perf_counter() - t_start
    return summary


def _run(spec, store, stops: StopSignals, *, backend, workers, dask_local, scheduler, time_limit_s, retries,
         progress, validate, max_cases, lease_s) -> BatchSummary:
    if not isinstance(spec, BatchSpec):
        spec = load_spec(spec)
    backend_options = {"workers": workers, "dask_local": dask_local, "scheduler": scheduler} if backend is None else {}
    prep = prepare(spec, validate=validate, time_limit_s=time_limit_s, retries=retries, max_cases=max_cases,
                   lease_s=lease_s, **backend_options)
    store = Path(store)
    check_store_path(store)
    cases = spec.cases()
    summary = BatchSummary(total=len(cases), time_limit_s=prep.time_limit_s, time_limit_source=prep.time_limit_source)
    db = ResultsStore(store) if store.exists() else None  # a new store is created once the backend is up
    own = backend is None
    try:
        stored = db.done() if db is not None else set()
        pending = [c for c in cases if c.hash not in stored]
        summary.skipped = len(cases) - len(pending)
        if not pending:
            summary.backend = "none (nothing to do)"
        else:
            if own:
                from flapopt.batch.backends import make_backend

                backend = make_backend(workers=workers, dask_local=dask_local, scheduler=scheduler,
                                       time_limit_s=prep.time_limit_s, build_time_limit_s=spec.run.build_time_limit_s)
            if db is None:
                with stops.held():
                    db = ResultsStore(store)
            summary.backend = backend.describe()
            summary.runner = runner_id()
            _drive(spec, prep, db, backend, pending, summary, progress, max_cases, stops)
        if db is not None:
            db.verify()
    except StoreError as exc:
        raise StoreError(_store_failure(exc, summary), exc.kind) from exc
    except KeyboardInterrupt as exc:  # Ctrl-C, SIGTERM, SIGHUP: _drive has released the leases
        raise BatchInterrupted(getattr(exc, "signum", signal.SIGINT), kept=_kept(db, cases, summary),
                               total=len(cases)) from None
    finally:
        try:
            if own and backend is not None:
                backend.close()
        finally:
            if db is not None:
                db.close()
    return summary


def _kept(db: ResultsStore | None, cases: list, summary: BatchSummary) -> int | None:
    """Finished results of these cases in the store, counted there (the run's own tally may lag a commit)."""
    if db is None:
        return None
    try:
        stored = db.done()
    except StoreError:
        return summary.skipped + summary.ran
    return sum(c.hash in stored for c in cases)


def _store_failure(exc: StoreError, summary: BatchSummary) -> str:
    n = summary.ran
    tail = {
        "removed": f"the {n} case(s) this run stored went with it; stopped",
        "replaced": f"the {n} case(s) this run stored are in the file it had opened, no longer at that path; stopped",
        "full": f"the {n} case(s) stored by this run are kept; free space and rerun the same command to resume",
    }.get(exc.kind, f"the {n} case(s) stored by this run are kept; rerun the same command to resume")
    return f"{exc}; {tail}"


def _drive(spec, prep: Prepared, db: ResultsStore, backend, cases: list, summary: BatchSummary, progress: bool,
           max_cases: int | None, stops: StopSignals | None = None) -> None:
    from tqdm import tqdm

    owner, lease_s = summary.runner, prep.lease_s
    by_hash = {c.hash: c for c in cases}
    todo = deque(cases)  # not claimed yet, in spec order
    held: list = []  # leased by other live runners: looked at again on every claim
    reserve: deque = deque()  # claimed by this run, not submitted yet
    inflight: dict[str, object] = {}
    budget = math.inf if max_cases is None else max_cases
    attempts: Counter = Counter()
    statuses: Counter = Counter()
    solve_times, overheads, objectives = [], [], []
    hold = stops.held if stops is not None else contextlib.nullcontext
    bar = tqdm(total=summary.total, initial=summary.skipped, disable=not progress, file=sys.stderr,
               unit="case", dynamic_ncols=True, desc=spec.name or "batch")

    def refill() -> None:
        nonlocal budget
        want = int(min(backend.capacity, budget))  # claim ahead: one transaction per ~capacity cases
        while want > 0 and (todo or held):
            window = [c.hash for c in held]
            while todo and len(window) < len(held) + max(64, 4 * want):
                window.append(todo.popleft().hash)
            with hold():  # a claim is one transaction: a signal waits for its end
                claim = db.claim(window, want, owner, lease_s)
            held[:] = [by_hash[h] for h in claim.held]
            todo.extendleft(by_hash[h] for h in reversed(claim.unexamined))
            reserve.extend(by_hash[h] for h in claim.claimed)
            budget -= len(claim.claimed)
            summary.taken_over += claim.taken_over
            summary.done_elsewhere += len(claim.done)
            bar.update(len(claim.done))
            if claim.claimed or not todo:  # else the whole window was stored or held: look further
                return

    keeper = LeaseKeeper(db.path, owner, lease_s).start()
    try:
        tell = getattr(backend, "set_remaining", None)
        while True:
            keeper.check()
            if tell is not None:
                tell(len(todo) + len(held) + len(reserve) + len(inflight))
            while len(inflight) < backend.capacity:
                if not reserve:
                    refill()
                if not reserve:
                    break
                case = reserve.popleft()
                attempts[case.hash] += 1
                inflight[case.hash] = case
                backend.submit(case.hash, {
                    "problem": prep.resolved, "fixed": spec.fixed, "params": case.params, "start": case.start,
                    "seed": case.seed, "max_iter": spec.max_iter, "warm_start": None,
                    "time_limit_s": prep.time_limit_s, "build_time_limit_s": spec.run.build_time_limit_s,
                })
            if not inflight:
                if budget > 0 and held:  # other runners hold the rest: wait until stored or expired
                    time.sleep(min(1.0, lease_s / 4))
                    continue
                break
            key, outcome = backend.next_result()
            case = inflight.pop(key)
            if outcome.get("kind") == "fault":
                raise BatchFault(f"case {key} could not be dispatched ({_one_line(outcome.get('error'))}); "
                                 f"it is not recorded; rerun the same command to resume")
            if outcome.get("kind") == "crashed" and attempts[key] <= prep.retries:
                summary.retried += 1
                reserve.appendleft(case)  # still leased by this run
                continue
            row = _row(spec, case, outcome, attempts[key])
            bar.update(1)
            with hold():  # a result in hand is stored before a signal stops the run
                inserted = db.insert(row, owner=owner)
            if not inserted:
                summary.duplicates += 1
                continue
            summary.ran += 1
            statuses[row["status"]] += 1
            if row["success"]:
                summary.succeeded += 1
                if row["objective"] is not None:
                    objectives.append(row["objective"])
            else:
                summary.failed += 1
            if outcome.get("call_time_s") is not None and outcome.get("wall_time_s") is not None:
                solve_times.append(outcome["call_time_s"])
                overheads.append(outcome["wall_time_s"] - outcome["call_time_s"] - (outcome.get("build_time_s") or 0)
                                 - (outcome.get("startup_time_s") or 0))
            bar.set_postfix(ok=summary.succeeded, failed=summary.failed, refresh=False)
    finally:
        keeper.stop()
        try:  # unfinished claims become claimable at once (best effort: the store may be gone)
            with hold():
                db.release(owner)
        except StoreError:
            pass
        bar.close()
        summary.statuses = dict(statuses.most_common())
        summary.best_objective = min(objectives) if objectives else None
        summary.median_solve_s = statistics.median(solve_times) if solve_times else None
        summary.median_overhead_s = statistics.median(overheads) if overheads else None


def format_summary(summary: BatchSummary, store: str | Path | None = None) -> str:
    """Format a summary as a small plain-text table.

    Parameters
    ----------
    summary : BatchSummary
        What :func:`run_batch` returned.
    store : str or pathlib.Path, optional
        Store path to mention.

    Returns
    -------
    str
    """
    def fmt(v, unit=""):
        return "-" if v is None else (f"{v:.6g}{unit}" if isinstance(v, float) else f"{v}{unit}")

    rate = summary.ran / summary.wall_time_s if summary.wall_time_s > 0 and summary.ran else None
    lines = [
        ("backend", summary.backend), ("cases in spec", summary.total), ("already stored", summary.skipped),
        ("run now", summary.ran), ("succeeded", summary.succeeded), ("failed", summary.failed),
        ("worker retries", summary.retried), ("done by others", summary.done_elsewhere),
        ("lease takeovers", summary.taken_over), ("best objective", fmt(summary.best_objective)),
        ("time limit", f"{summary.time_limit_s:g} s ({summary.time_limit_source})"),
        ("wall time", fmt(summary.wall_time_s, " s")), ("throughput", fmt(rate, " cases/s")),
        ("median solve", fmt(summary.median_solve_s, " s")), ("median overhead", fmt(summary.median_overhead_s, " s")),
    ]
    if summary.duplicates:
        lines.insert(8, ("solved twice", summary.duplicates))
    if store is not None:
        lines.append(("store", str(store)))
    width = max(len(k) for k, _ in lines)
    out = [f"{k:<{width}}  {v}" for k, v in lines]
    if summary.statuses:
        out.append("")
        sw = max(6, *(len(s) for s in summary.statuses))
        out.append(f"{'status':<{sw}}  count")
        out.append(f"{'-' * sw}  -----")
        out.extend(f"{s:<{sw}}  {n}" for s, n in summary.statuses.items())
    return "\n".join(out)

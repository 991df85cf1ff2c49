"""Verdicts of ``flapopt reproduce``: each row is judged by a stated test, never by a typed-in status.

A :class:`Row` holds the seed's value, flapopt's value and a ``check``:

* :class:`Tol` when the seed gives a number: ``agrees`` if |flapopt − seed| ≤ max(abs, rel·|seed|),
  otherwise ``differs``. The tolerance and the reason for it are stored in the row;
* :class:`Claim` when the seed makes a qualitative statement ("X increases with Y", "maximally
  0.2 %"): the study computes the predicate, and the row stores it in words with its threshold.
  The helpers :func:`above`, :func:`below`, :func:`between`, :func:`ordered` and :func:`all_of`
  write the words from the same numbers the comparison uses;
* no check: ``info``. This is allowed only when the seed gives nothing to compare with. A row that
  has a seed number but no tolerance is rejected when it is built.

``Row.status`` is a property, so it is recomputed from the numbers every time it is read.

The expected verdict of every row is kept in one table in ``docs/reproduction.md``, between
:data:`TABLE_BEGIN` and :data:`TABLE_END`. :func:`expected_line` writes a row's line of that table
and :func:`parse_expected` reads the table back; ``tests/test_reproduce.py`` checks every row of a
run against it.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable

import numpy as np

AGREES, DIFFERS, INFO = "agrees", "differs", "info"
VERDICTS = (AGREES, DIFFERS, INFO)
TABLE_BEGIN = "<!-- verdicts:begin -->"
TABLE_END = "<!-- verdicts:end -->"
TABLE_HEADER = ("| study | quantity | seed | test | why this test | verdict |", "|---|---|---|---|---|---|")


def is_number(v) -> bool:
    """A real number (not a bool, not text)."""
    return isinstance(v, int | float | np.integer | np.floating) and not isinstance(v, bool | np.bool_)


@dataclasses.dataclass(frozen=True)
class Tol:
    """Agreement with a seed number: |flapopt − seed| ≤ max(``abs``, ``rel``·|seed|).

    ``abs = rel = 0`` asks for exact equality (e.g. integer orders). ``why`` is the one-line reason
    for the size of the tolerance (digits printed, read off a figure, a coarser method, ...).
    """

    abs: float = 0.0
    rel: float = 0.0
    why: str = ""

    def __post_init__(self):
        if not (math.isfinite(self.abs) and math.isfinite(self.rel) and self.abs >= 0 and self.rel >= 0):
            raise ValueError(f"tolerances must be finite and ≥ 0, got abs={self.abs}, rel={self.rel}")
        if not self.why:
            raise ValueError("a tolerance needs its reason (why)")

    def bound(self, seed: float) -> float:
        """The largest |flapopt − seed| that still agrees."""
        return max(self.abs, self.rel * abs(seed))

    def holds(self, seed, value) -> bool:
        return bool(math.isfinite(value) and abs(value - seed) <= self.bound(seed))

    @property
    def text(self) -> str:
        r = f"{100 * self.rel:g} %"
        if self.abs and self.rel:
            return f"|Δ| ≤ max({self.abs:g}, {r} of the seed)"
        if self.abs or self.rel:
            return f"|Δ| ≤ {self.abs:g}" if self.abs else f"|Δ| ≤ {r}"
        return "exact"


@dataclasses.dataclass(frozen=True)
class Claim:
    """A qualitative statement of the seed, tested by a computed predicate.

    ``holds`` is the predicate's value and ``test`` says in words what was computed, including the
    threshold. ``why`` (optional) gives the reason for the threshold.
    """

    holds: bool
    test: str
    why: str = ""

    def __post_init__(self):
        if not isinstance(self.holds, bool | np.bool_):
            raise TypeError(f"Claim.holds must be a bool, got {type(self.holds).__name__}")
        object.__setattr__(self, "holds", bool(self.holds))
        if not self.test:
            raise ValueError("a claim needs its test in words")

    @property
    def text(self) -> str:
        return self.test


def above(value: float, limit: float, what: str, why: str = "") -> Claim:
    """``value > limit``; the words say ``what > limit``."""
    return Claim(bool(value > limit), f"{what} > {limit:g}", why)


def below(value: float, limit: float, what: str, why: str = "") -> Claim:
    """``value < limit``; the words say ``what < limit``."""
    return Claim(bool(value < limit), f"{what} < {limit:g}", why)


def between(value: float, lo: float, hi: float, what: str, why: str = "") -> Claim:
    """``lo < value < hi``."""
    return Claim(bool(lo < value < hi), f"{lo:g} < {what} < {hi:g}", why)


def ordered(values: dict[str, float], why: str = "") -> Claim:
    """The values are strictly decreasing in the order given: ``a > b > c``."""
    v = list(values.values())
    return Claim(all(x > y for x, y in zip(v, v[1:], strict=False)), " > ".join(values), why)


def all_of(*claims: Claim, why: str = "") -> Claim:
    """Every claim holds; the words join theirs with "and"."""
    return Claim(all(c.holds for c in claims), " and ".join(c.test for c in claims),
                 why or "; ".join(c.why for c in claims if c.why))


def verdict(seed, value, check: Tol | Claim | None) -> str:
    """``agrees``, ``differs`` or ``info`` for one row (see the module docstring)."""
    if check is None:
        if is_number(seed):
            raise ValueError(f"the seed gives a number ({seed}) but the row has no tolerance")
        return INFO
    if isinstance(check, Tol):
        if not (is_number(seed) and is_number(value)):
            raise TypeError(f"a tolerance compares numbers, got seed={seed!r}, flapopt={value!r}")
        return AGREES if check.holds(float(seed), float(value)) else DIFFERS
    if isinstance(check, Claim):
        return AGREES if check.holds else DIFFERS
    raise TypeError(f"check must be Tol, Claim or None, got {type(check).__name__}")


@dataclasses.dataclass
class Row:
    """One claim of the seed. ``seed`` and ``flapopt`` are numbers or short texts.

    ``check`` decides the verdict (``status``); ``explanation`` says why the values differ or
    gives context; ``unit`` is the unit of numeric values.
    """

    study: str
    quantity: str
    seed: object
    flapopt: object
    check: Tol | Claim | None = None
    explanation: str = ""
    unit: str = ""

    def __post_init__(self):
        verdict(self.seed, self.flapopt, self.check)  # a row that cannot be judged fails here

    @property
    def status(self) -> str:
        return verdict(self.seed, self.flapopt, self.check)

    @property
    def test(self) -> str:
        """The tolerance or predicate in words ("" for ``info``)."""
        return self.check.text if self.check is not None else ""

    @property
    def why(self) -> str:
        return self.check.why if self.check is not None else ""

    @property
    def difference(self) -> str:
        if is_number(self.seed) and is_number(self.flapopt) and math.isfinite(self.flapopt):
            d = self.flapopt - self.seed
            rel = f" ({100 * d / self.seed:+.1f} %)" if self.seed != 0 else ""
            return f"{d:+.4g}{rel}"
        return "—"

    def to_dict(self) -> dict:
        return {"study": self.study, "quantity": self.quantity, "unit": self.unit, "seed": plain(self.seed),
                "flapopt": plain(self.flapopt), "difference": self.difference, "test": self.test,
                "why": self.why, "status": self.status, "explanation": self.explanation}


def plain(v):
    """numpy scalars as Python numbers (for JSON)."""
    if isinstance(v, np.generic):
        return v.item()
    return v


def fmt(v) -> str:
    """A table cell for a seed or flapopt value (4 significant digits for numbers)."""
    if isinstance(v, bool):
        return str(v)
    if is_number(v):
        v = float(v)
        return f"{v:.4g}" if math.isfinite(v) else "n/a"
    return str(v)


def cell(text: str) -> str:
    """Escape a markdown table cell (pipes already escaped are kept)."""
    return str(text).replace("\\|", "|").replace("|", "\\|").replace("\n", " ")


def quantity_label(row: Row | dict) -> str:
    """The quantity with its unit, e.g. ``Table 5.2 ω₁ [Hz]``: a row's key within its study."""
    d = row.to_dict() if isinstance(row, Row) else row
    return d["quantity"] + (f" [{d['unit']}]" if d["unit"] else "")


def expected_line(row: Row | dict) -> str:
    """The row's line of the expected-verdict table in docs/reproduction.md.

    ``row`` is a :class:`Row` or its :meth:`Row.to_dict` (the ``--json`` output).
    """
    d = row.to_dict() if isinstance(row, Row) else row
    cells = [d["study"], quantity_label(d), fmt(d["seed"]), d["test"], d["why"], d["status"]]
    return "| " + " | ".join(cell(c) for c in cells) + " |"


def expected_table(rows: Iterable[Row | dict]) -> str:
    """The whole table, with its markers, for a list of rows."""
    return "\n".join([TABLE_BEGIN, *TABLE_HEADER, *(expected_line(r) for r in rows), TABLE_END])


def split_cells(line: str) -> list[str]:
    """The cells of one markdown table line; ``\\|`` is a pipe inside a cell."""
    body = line.strip()
    if not (body.startswith("|") and body.endswith("|")):
        raise ValueError(f"not a table line: {line!r}")
    cells, cur, i = [], "", 1
    while i < len(body) - 1:
        if body[i] == "\\" and body[i + 1] == "|":
            cur += "|"
            i += 2
            continue
        if body[i] == "|":
            cells.append(cur.strip())
            cur = ""
        else:
            cur += body[i]
        i += 1
    cells.append(cur.strip())
    return cells


def parse_expected(text: str) -> dict[tuple[str, str], str]:
    """The expected-verdict table of a document: ``{(study, quantity label): line}``.

    Raises ``ValueError`` if the markers are missing, a line is malformed, a verdict is unknown
    or a (study, quantity) appears twice.
    """
    try:
        block = text.split(TABLE_BEGIN, 1)[1].split(TABLE_END, 1)[0]
    except IndexError:
        raise ValueError(f"no {TABLE_BEGIN} … {TABLE_END} table") from None
    lines = [ln for ln in block.strip().splitlines() if ln.strip()]
    if tuple(ln.strip() for ln in lines[:2]) != TABLE_HEADER:
        raise ValueError(f"the table must start with {TABLE_HEADER[0]!r}")
    out: dict[tuple[str, str], str] = {}
    for ln in lines[2:]:
        c = split_cells(ln)
        if len(c) != len(TABLE_HEADER[1].split("|")) - 2:
            raise ValueError(f"expected 6 cells: {ln!r}")
        if c[-1] not in VERDICTS:
            raise ValueError(f"unknown verdict {c[-1]!r}: {ln!r}")
        key = (c[0], c[1])
        if key in out:
            raise ValueError(f"row listed twice: {key}")
        out[key] = ln.strip()
    return out

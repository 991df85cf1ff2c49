"""Rules for the values a problem accepts: ``parameter_info`` (solve parameters) and ``fixed_info``
(the factory's ``[fixed]`` settings), checked by the runner before anything is built or solved.

A rule is a dict with any of ``type`` (one of :data:`PARAMETER_TYPES`), ``gt``, ``ge``, ``lt``,
``le`` (bounds of a number), ``choices`` (allowed values) and ``doc`` / ``unit`` (text for
messages); see ``docs/batch.md``.
"""

from __future__ import annotations

import math

from flapopt.errors import InputError

__all__ = ["PARAMETER_TYPES", "parameter_rules", "fixed_rules", "describe_rule", "check_value"]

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


def parameter_rules(defaults: dict, info=None, *, problem: str = "problem",
                    attribute: str = "parameter_info") -> dict[str, dict]:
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
    attribute : str
        The attribute the rules come from, for messages.

    Returns
    -------
    dict
        name -> rule (with ``type`` always set).

    Raises
    ------
    flapopt.errors.InputError
        If ``parameter_info`` is malformed or names an unknown parameter.
    """
    where = f"problem {problem!r}: {attribute}"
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


def fixed_rules(info, *, problem: str = "problem") -> dict[str, dict] | None:
    """The rules of a factory's ``fixed_info`` (setting name -> rule), or None if it declares none.

    The settings have no defaults the runner could see (they are keyword arguments of the
    factory), so a rule without ``type`` allows any value of its other constraints.

    Raises
    ------
    flapopt.errors.InputError
        If ``fixed_info`` is malformed.
    """
    if info is None:
        return None
    if not isinstance(info, dict):
        raise InputError(f"problem {problem!r}: fixed_info must be a dict name -> rule, got {type(info).__name__}")
    return parameter_rules(dict.fromkeys(info), info, problem=problem, attribute="fixed_info")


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

"""Batch specs: sweep expansion, stable case hashes and clear errors on bad input."""

from __future__ import annotations

import pytest

from flapopt.batch.spec import case_hash, load_spec, parse_spec
from flapopt.errors import InputError


def _spec(sweep, **top):
    return parse_spec({"problem": "pkg.mod:factory", "sweep": sweep, **top})


def test_grid_expands_to_product_times_starts():
    spec = _spec({"method": "grid", "parameters": {"a": [1.0, 2.0, 3.0], "b": {"low": 0, "high": 1, "num": 5}}},
                 starts=4)
    cases = spec.cases()
    assert len(cases) == 3 * 5 * 4
    assert len({c.hash for c in cases}) == len(cases)
    assert spec.swept_parameters() == ["a", "b"]
    assert sorted({c.params["b"] for c in cases}) == [0.0, 0.25, 0.5, 0.75, 1.0]
    # the same start uses the same seed at every sweep point, different starts differ
    seeds = {(c.start, c.seed) for c in cases}
    assert len(seeds) == 4


def test_case_hash_is_stable_and_order_independent():
    h = case_hash("problems/hover_power.py", {"n": 40}, {"omega1": 150.0, "f": 25.0}, 0, 7, None)
    assert h == case_hash("problems/hover_power.py", {"n": 40}, {"f": 25.0, "omega1": 150.0}, 0, 7, None)
    assert len(h) == 20 and int(h, 16) >= 0
    # pinned value: a change here silently invalidates every user's resume
    assert case_hash("m:f", {}, {"a": 1.0}, 0, 0, None) == PINNED
    for changed in (case_hash("m:f", {}, {"a": 1.5}, 0, 0, None), case_hash("m:f", {"n": 1}, {"a": 1.0}, 0, 0, None),
                    case_hash("m:f", {}, {"a": 1.0}, 1, 0, None), case_hash("m:f", {}, {"a": 1.0}, 0, 0, 50)):
        assert changed != PINNED


PINNED = "3f6fb6a676d5a075f55d"


def test_extending_a_spec_keeps_the_old_hashes():
    small = _spec({"parameters": {"a": [1.0, 2.0]}}, starts=2)
    big = _spec({"parameters": {"a": [1.0, 2.0, 3.0]}}, starts=3)
    old, new = {c.hash for c in small.cases()}, {c.hash for c in big.cases()}
    assert old < new
    assert len(new - old) == 9 - 4


@pytest.mark.parametrize("method", ["random", "lhs"])
def test_sampled_sweeps_are_reproducible_and_in_range(method):
    sweep = {"method": method, "samples": 20, "seed": 3,
             "parameters": {"a": {"low": 1.0, "high": 2.0}, "b": {"low": 1e-3, "high": 1e3, "log": True}}}
    p1, p2 = _spec(sweep).points(), _spec(dict(sweep)).points()
    assert p1 == p2 and len(p1) == 20
    assert all(1.0 <= p["a"] <= 2.0 and 1e-3 <= p["b"] <= 1e3 for p in p1)
    other = _spec({**sweep, "seed": 4}).points()
    assert other != p1
    if method == "lhs":  # exactly one sample per stratum of each parameter
        assert sorted(int((p["a"] - 1.0) * 20) for p in p1) == list(range(20))


def test_list_sweep_and_duplicate_points_collapse():
    spec = parse_spec({"problem": "m:f", "sweep": {"cases": [{"a": 1}, {"a": 2}, {"a": 1}]}, "starts": 2})
    assert len(spec.points()) == 3
    assert len(spec.cases()) == 4


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"sweep": {"parameters": {"a": [1]}}}, "must name the problem"),
        ({"problem": "m:f"}, "no [sweep] table"),
        ({"problem": "m:f", "sweep": {"parameters": {}}}, "sweep is empty"),
        ({"problem": "m:f", "sweep": {"parameters": {"a": []}}}, "sweep is empty"),
        ({"problem": "m:f", "sweep": {"cases": []}}, "sweep is empty"),
        ({"problem": "m:f", "sweep": {"method": "lhs", "samples": 0, "parameters": {"a": {"low": 0, "high": 1}}}},
         "samples"),
        ({"problem": "m:f", "sweep": {"method": "lhs", "samples": 3, "parameters": {"a": {"low": 2, "high": 1}}}},
         "low must be <= high"),
        ({"problem": "m:f", "sweep": {"method": "sobol", "parameters": {"a": [1]}}}, "sweep method"),
        ({"problem": "m:f", "sweep": {"parameters": {"a": [1]}}, "strats": 3}, "unknown spec key"),
        ({"problem": "m:f", "sweep": {"parameters": {"a": [1]}}, "starts": 0}, "starts must be"),
        ({"problem": "m:f", "sweep": {"parameters": {"a": [1]}}, "run": {"time_limit_s": -1}}, "time_limit_s"),
    ],
)
def test_bad_specs_raise_input_error(data, message):
    with pytest.raises(InputError, match=message.replace("[", r"\[").replace("]", r"\]")):
        parse_spec(data)


def test_malformed_toml_names_the_file(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('problem = "m:f"\n[sweep\n')
    with pytest.raises(InputError, match="bad.toml': not valid TOML"):
        load_spec(bad)
    with pytest.raises(InputError, match="missing.toml'.*file not found"):
        load_spec(tmp_path / "missing.toml")


def test_every_point_is_checked_by_rules_and_hook_and_all_invalid_ones_are_counted():
    import batch_problems as bp

    from flapopt.batch.runner import check_cases

    spec = parse_spec({"problem": "m:f", "sweep": {"parameters": {"sleep_s": [0.5, 0.0, 0.7], "b": [1.0, -1.0]}}})
    with pytest.raises(InputError, match=r"sweep point 1 of 6 \(sleep_s = 0.5, b = 1.0\): sleep_s = 0.5 needs "
                                         r"inject = 'sleep'; and 4 more invalid value\(s\)"):
        check_cases(spec, bp.rosenbrock())
    good = parse_spec({"problem": "m:f", "sweep": {"parameters": {"a": [1, 2.5], "b": [1e-3]}}, "starts": 3})
    assert check_cases(good, bp.rosenbrock()) == 2  # distinct parameter sets, not cases


@pytest.mark.parametrize(
    ("info", "message"),
    [
        ({"omega": {"gt": 0}}, "names unknown parameter"),
        ({"a": {"minimum": 0}}, "must be a dict with keys among"),
        ({"a": {"type": "float"}}, "type must be one of"),
        ({"a": {"gt": "0"}}, "gt must be a number"),
        ([("a", {})], "must be a dict name -> rule"),
    ],
)
def test_malformed_parameter_info_is_reported_against_the_problem(info, message):
    from flapopt.batch.spec import parameter_rules

    with pytest.raises(InputError, match=f"problem 'p.py': parameter_info.*{message}"):
        parameter_rules({"a": 1.0}, info, problem="p.py")


@pytest.mark.parametrize(
    ("default", "value", "ok"),
    [(1.0, 2, True), (1.0, True, False), (1.0, "1.5", False), (3, 3.0, False), (3, 4, True), ("x", 1, False),
     (False, 0, False), (None, "anything", True)],
)
def test_generic_types_follow_the_default(default, value, ok):
    from flapopt.batch.spec import check_value, parameter_rules

    assert check_value(value, parameter_rules({"p": default})["p"]) is ok

"""``flapopt reproduce``: every study runs (fast variants) and every row has the verdict the docs state.

The expected verdicts are one table in docs/reproduction.md (between the ``verdicts`` markers).
Each study's test runs it once through the CLI and checks each row against its line of that table:
the seed value, the test (tolerance or predicate), the reason for it and the verdict. A row whose
number drifts out of its tolerance therefore turns to ``differs`` and fails here.
"""

import json
import math
import pathlib

import pytest

from flapopt.cli import main
from flapopt.studies import reproduce as rp
from flapopt.studies import verdicts as vd

DOC = pathlib.Path(__file__).resolve().parents[1] / "docs" / "reproduction.md"


@pytest.fixture(scope="module")
def expected():
    return vd.parse_expected(DOC.read_text())


def _run(name, tmp_path, capsys):
    code = main(["reproduce", "--only", name, "--fast", "--no-figures", "--out", str(tmp_path), "--json"])
    out = capsys.readouterr().out
    report = json.loads((tmp_path / "reproduction.json").read_text())
    assert report["studies"][0]["status"] != "skipped", report["studies"][0]["message"]  # every module is in the tree
    assert code == 0, report["studies"]
    return json.loads(out)


@pytest.mark.parametrize("name", list(rp.STUDIES))
def test_each_study_runs_and_every_row_has_the_documented_verdict(name, tmp_path, capsys, expected):
    rows = _run(name, tmp_path, capsys)
    assert rows and all(r["study"] == name for r in rows)
    assert all(r["status"] in vd.VERDICTS for r in rows)
    assert all(r["explanation"] for r in rows if r["status"] == "differs")  # every "differs" says why
    assert all(r["test"] for r in rows if r["status"] != "info")  # every verdict states its test
    assert not any(r["test"] for r in rows if r["status"] == "info")
    keys = [(name, vd.quantity_label(r)) for r in rows]
    assert len(set(keys)) == len(keys), "a quantity appears twice in one study"
    documented = {k for k in expected if k[0] == name}
    assert set(keys) == documented, (f"rows not in docs/reproduction.md: {sorted(set(keys) - documented)}; "
                                     f"documented but not produced: {sorted(documented - set(keys))}")
    wrong = [f"docs: {expected[k]}\nrun:  {vd.expected_line(r)}" for k, r in zip(keys, rows, strict=True)
             if vd.expected_line(r) != expected[k]]
    assert not wrong, "rows differ from docs/reproduction.md:\n" + "\n".join(wrong)
    md = (tmp_path / "REPRODUCTION.md").read_text()
    assert md.count(f"| {name} |") >= len(rows)


def test_the_documented_table_covers_exactly_the_registered_studies(expected):
    assert {study for study, _ in expected} == set(rp.STUDIES)
    assert DOC.read_text().count(vd.TABLE_BEGIN) == 1


def _row_of(rows, quantity):
    (row,) = [r for r in rows if r.quantity.startswith(quantity)]
    return row


def _eq_3_1_off_by_one_percent(mp):
    import flapopt.studies.ch3_measurement as me

    orig = me.strain_from_voltage
    mp.setattr(me, "strain_from_voltage", lambda v: 1.01 * orig(v))


def _numeric_peaks_below_the_analytic_ones(mp):
    import flapopt.studies.ch2_analytic as an

    orig = an.run

    def run(fast):
        r = orig(fast)
        r["forward"]["peak_ratio_local"] = 0.97
        return r

    mp.setattr(an, "run", run)


@pytest.mark.parametrize("study, quantity, patch", [
    ("ch3_measurement", "Eq. 3.1", _eq_3_1_off_by_one_percent),  # a seed number with a tolerance
    ("ch2_analytic", "Fig. 2.9 numeric/analytic peak ratio", _numeric_peaks_below_the_analytic_ones),  # a claim
])
def test_a_perturbed_value_flips_its_row_to_differs(study, quantity, patch, tmp_path, monkeypatch):
    ctx = rp.Context(fast=True, out=tmp_path, figures=False)
    assert _row_of(rp.STUDIES[study][1](ctx), quantity).status == "agrees"
    patch(monkeypatch)
    assert _row_of(rp.STUDIES[study][1](ctx), quantity).status == "differs"


def test_a_perturbed_lift_moves_the_verdict_both_ways(tmp_path, monkeypatch):
    """No verdict is typed in: scaling flapopt's lift by 1.25/1.164 makes the seed's 1.25 agree, and
    the added-mass row, which agreed with nothing before, still differs."""
    import flapopt.analysis.wingbeat as wb

    ctx = rp.Context(fast=True, out=tmp_path, figures=False)
    before = {r.quantity: r for r in rp.study_lift(ctx)}
    no_am = "§4.2.2 max mean vertical force / weight, no added mass"
    assert before[no_am].status == "differs"
    scale = 1.25 / before[no_am].flapopt
    orig = wb.evaluate_wingbeat

    def scaled(*args, **kw):
        out = orig(*args, **kw)
        out.summary["lift_to_weight"] *= scale
        return out

    monkeypatch.setattr(wb, "evaluate_wingbeat", scaled)
    after = {r.quantity: r for r in rp.study_lift(ctx)}
    assert after[no_am].flapopt == pytest.approx(1.25, rel=1e-9)
    assert after[no_am].status == "agrees"
    assert after["§4.2.2 max mean vertical force / weight, with added mass"].status == "differs"


def test_tolerances_and_claims():
    t = vd.Tol(abs=0.01, why="grid step")
    assert vd.Row("s", "q", 0.23, 0.2257, t).status == "agrees"
    assert vd.Row("s", "q", 0.23, 0.2401, t).status == "differs"
    assert vd.Row("s", "q", 0.23, math.nan, t).status == "differs"
    r = vd.Tol(rel=0.02, why="3 digits")
    assert r.holds(84.6, 83.07) and not r.holds(84.6, 82.8)
    assert vd.Tol(abs=0.5, rel=0.1, why="x").bound(2.0) == 0.5 and vd.Tol(abs=0.5, rel=0.1, why="x").bound(10.0) == 1.0
    assert vd.Tol(why="integer").holds(2, 2) and not vd.Tol(why="integer").holds(2, 2.0000001)
    assert vd.Row("s", "q", "text", "text").status == "info"
    assert vd.Row("s", "q", "claim", 0.5, vd.below(0.5, 1.0, "x")).status == "agrees"
    assert vd.Row("s", "q", "claim", 1.5, vd.below(1.5, 1.0, "x")).status == "differs"
    assert vd.below(0.5, 1.0, "x").test == "x < 1"
    c = vd.all_of(vd.above(3, 2, "a"), vd.between(5, 0, 4, "b"))
    assert not c.holds and c.test == "a > 2 and 0 < b < 4"
    assert vd.ordered({"a": 3, "b": 2, "c": 1}).holds and not vd.ordered({"a": 3, "b": 4}).holds
    with pytest.raises(ValueError, match="no tolerance"):
        vd.Row("s", "q", 0.23, 0.2257)  # a seed number must come with a tolerance
    with pytest.raises(ValueError, match="reason"):
        vd.Tol(abs=0.1)
    with pytest.raises(TypeError):
        vd.Row("s", "q", "text", 1.0, t)  # a tolerance needs numbers
    with pytest.raises(TypeError):
        vd.Claim(1, "x")


def test_expected_table_round_trip():
    rows = [vd.Row("s", "a |x| b", 1.0, 1.001, vd.Tol(rel=0.01, why="w"), unit="Hz"),
            vd.Row("s", "c", "claim", "v", vd.Claim(False, "|y| < 1"), "because")]
    parsed = vd.parse_expected("intro\n" + vd.expected_table(rows) + "\nafter")
    assert list(parsed) == [("s", "a |x| b [Hz]"), ("s", "c")]
    assert parsed[("s", "c")] == vd.expected_line(rows[1]) and parsed[("s", "c")].endswith("| differs |")
    with pytest.raises(ValueError, match="twice"):
        vd.parse_expected(vd.expected_table(rows + rows[:1]))
    with pytest.raises(ValueError, match="verdict"):
        vd.parse_expected(vd.expected_table(rows).replace("| differs |", "| slip |"))
    with pytest.raises(ValueError, match="table"):
        vd.parse_expected("no table here")


def test_figures_are_written(tmp_path, capsys):
    assert main(["reproduce", "--only", "ch2_analytic", "--fast", "--out", str(tmp_path)]) == 0
    assert (tmp_path / "fig2_9_analytic_vs_numeric.png").stat().st_size > 10_000
    assert "fig2_9_analytic_vs_numeric.png" in (tmp_path / "REPRODUCTION.md").read_text()
    assert "wrote" in capsys.readouterr().out


def test_bad_input_exits_2(tmp_path, capsys):
    assert main(["reproduce", "--only", "nope", "--out", str(tmp_path)]) == 2
    assert "--only" in capsys.readouterr().err
    f = tmp_path / "file"
    f.write_text("x")
    assert main(["reproduce", "--only", "lift", "--out", str(f)]) == 2


def test_list(capsys):
    assert main(["reproduce", "--list"]) == 0
    out = capsys.readouterr().out
    assert all(k in out for k in rp.STUDIES)


def test_a_failing_or_missing_study_does_not_stop_the_others(tmp_path, monkeypatch):
    def boom(ctx):
        raise RuntimeError("exploded")

    def missing(ctx):
        raise ImportError("No module named 'flapopt.nothing'")

    def good(ctx):
        return [rp.Row("good", "x", 2.0, 2.5, vd.Tol(abs=0.1, why="w"), "because")]

    monkeypatch.setattr(rp, "STUDIES", {"boom": ("", boom), "missing": ("", missing), "good": ("", good)})
    ctx = rp.Context(fast=True, out=tmp_path, figures=False)
    res = rp.run_studies(["boom", "missing", "good"], ctx, progress=False)
    assert [r.status for r in res] == ["failed", "skipped", "ok"]
    assert "exploded" in res[0].message
    rows = rp.table(res)
    assert rows == [{"study": "good", "quantity": "x", "unit": "", "seed": 2.0, "flapopt": 2.5,
                     "difference": "+0.5 (+25.0 %)", "test": "|Δ| ≤ 0.1", "why": "w", "status": "differs",
                     "explanation": "because"}]
    md = rp.write_report(res, ctx).read_text()
    assert "(study failed)" in md and "(study skipped)" in md
    assert "\\|Δ\\| ≤ 0.1" in md and "1 differs" in md
    assert main(["reproduce", "--only", "boom", "--out", str(tmp_path / "o"), "--no-figures"]) == 1


def test_row_difference_formatting():
    t = vd.Tol(abs=0.01, why="w")
    assert rp.Row("s", "q", 0.23, 0.1879, t).difference.startswith("-0.04")
    assert rp.Row("s", "q", "text", 1.0).difference == "—"
    assert rp.Row("s", "q", 0.0, 1e-15, t).difference == "+1e-15"

"""The documentation: it builds without warnings, its links resolve, it cites the seed by title, and a
number it reports in several places is one computed value.

* ``mkdocs build --strict`` (API from the docstrings) — skipped where mkdocs is not installed;
* every relative link and ``#anchor`` of README.md and docs/**/*.md points to a file and a heading
  that exist (always runs: mkdocs only reports anchors, and only when it is installed);
* the pages that introduce "the seed" name the dissertation, *Dynamic Modeling of Insect Flight
  Mechanisms*;
* the Young's modulus the flat 41 µm plate of Table 5.1 needs for the first mode of Table 5.2's optimum
  (84.6 Hz) is the same number on every page, and it is the one the plate FE gives now;
* the "Building the docs" section names commands that exist (the extra it installs has mkdocs).
"""

from __future__ import annotations

import importlib.util
import math
import pathlib
import re
import shutil
import subprocess
import sys
import tomllib
import unicodedata

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
PAGES = [ROOT / "README.md", *sorted(DOCS.rglob("*.md"))]
TITLE = "Dynamic Modeling of Insect Flight Mechanisms"


def _rel(page: pathlib.Path) -> str:
    return str(page.relative_to(ROOT))


@pytest.mark.skipif(importlib.util.find_spec("mkdocs") is None, reason="mkdocs is not installed (the test extra)")
def test_docs_build_strict(tmp_path):
    exe = shutil.which("mkdocs", path=str(pathlib.Path(sys.executable).parent)) or "mkdocs"
    p = subprocess.run([exe, "build", "--strict", "-q", "-d", str(tmp_path / "site")], cwd=ROOT,
                       capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stdout + p.stderr
    assert (tmp_path / "site" / "api" / "aero" / "index.html").exists()
    html = (tmp_path / "site" / "api" / "aero" / "index.html").read_text()
    assert "aero_loads" in html and "blade_element_loads" in html


# -- links and anchors ---------------------------------------------------------------------------------

_FENCE = re.compile(r"^\s*(```|~~~)")
_LINK = re.compile(r"(?<!!)\[(?:[^\]\[]|\[[^\]]*\])*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
_IMAGE = re.compile(r"!\[[^\]]*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
_HEADING = re.compile(r"^(#{1,6})\s+(.*?)\s*#*\s*$")


def _prose_lines(text: str) -> list[str]:
    """The lines of a Markdown page outside fenced code blocks, inline code spans removed."""
    out, fenced = [], False
    for line in text.splitlines():
        if _FENCE.match(line):
            fenced = not fenced
            out.append("")
            continue
        out.append("" if fenced else re.sub(r"(`+).*?\1", "", line))
    return out


def slugify(text: str) -> str:
    """The id Python-Markdown's toc extension (mkdocs' default) gives a heading's rendered text."""
    value = unicodedata.normalize("NFKD", text).encode("ascii", "ignore").decode("ascii")
    value = re.sub(r"[^\w\s-]", "", value).strip().lower()
    return re.sub(r"[-\s]+", "-", value)


def _rendered(heading: str) -> str:
    """A heading's text as rendered: links to their text, HTML tags, code and emphasis marks dropped."""
    text = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", heading)
    text = re.sub(r"<[^>]+>", "", text)
    return text.replace("`", "").replace("*", "")


def anchors(page: pathlib.Path) -> set[str]:
    """The heading ids of ``page`` (duplicates numbered ``_1``, ``_2`` as the toc extension does)."""
    seen: dict[str, int] = {}
    ids = set()
    fenced = False
    for line in page.read_text(encoding="utf-8").splitlines():
        if _FENCE.match(line):
            fenced = not fenced
            continue
        m = None if fenced else _HEADING.match(line)
        if not m:
            continue
        slug = slugify(_rendered(m.group(2)))
        n = seen.get(slug, 0)
        seen[slug] = n + 1
        ids.add(slug if n == 0 else f"{slug}_{n}")
    return ids


def _links(page: pathlib.Path) -> list[tuple[int, str]]:
    found = []
    for i, line in enumerate(_prose_lines(page.read_text(encoding="utf-8")), 1):
        found += [(i, m.group(1)) for m in _LINK.finditer(line)]
        found += [(i, m.group(1)) for m in _IMAGE.finditer(line)]
    return found


def test_the_slugs_are_those_of_mkdocs():
    assert slugify("6. Co-design: structure and kinematics together") == \
        "6-co-design-structure-and-kinematics-together"
    assert slugify(_rendered("Rotation-stage controller synthesis (`flapopt.stage`)")) == \
        "rotation-stage-controller-synthesis-flapoptstage"
    if importlib.util.find_spec("markdown") is not None:  # the implementation mkdocs uses, where installed
        from markdown.extensions.toc import slugify as md_slugify

        for text in ("§4.2.2 — lift of the Table 4.1 hawkmoth (γ = 0, φ_β swept)", "Who owns which layout",
                     "Wings as built: what the 774 GPa plate means, and which strut gives 83 Hz"):
            assert slugify(text) == md_slugify(text, "-")


@pytest.mark.parametrize("page", PAGES, ids=_rel)
def test_every_relative_link_and_anchor_resolves(page):
    bad = []
    for line, target in _links(page):
        if re.match(r"^[a-z][a-z0-9+.-]*:", target, re.I):  # https:, mailto:
            continue
        path, _, anchor = target.partition("#")
        dest = page if not path else (page.parent / path)
        if not dest.exists():
            bad.append(f"line {line}: {target} -> no such file {dest}")
            continue
        if anchor and dest.suffix == ".md" and anchor not in anchors(dest):
            bad.append(f"line {line}: {target} -> no heading with the id {anchor!r} in {_rel(dest.resolve())}")
    assert not bad, f"{_rel(page)}:\n" + "\n".join(bad)


def test_the_link_checker_finds_a_broken_link(tmp_path):
    (tmp_path / "a.md").write_text("# One\n\n## Two words\n\n[ok](#two-words) [bad](#three) "
                                   "`[in code](missing.md)`\n\n```\n[fenced](missing.md)\n```\n")
    page = tmp_path / "a.md"
    assert anchors(page) == {"one", "two-words"}
    assert [t for _, t in _links(page)] == ["#two-words", "#three"]


# -- the seed, cited by title --------------------------------------------------------------------------

CITING = ("README.md", "docs/index.md", "docs/model.md", "docs/validation.md", "docs/conventions.md",
          "docs/getting-started.md")
"""Pages that introduce the seed: each names the dissertation by its title, at or before the first
paragraph that says "seed"."""


@pytest.mark.parametrize("name", CITING)
def test_the_seed_is_cited_by_its_title(name):
    text = " ".join((ROOT / name).read_text(encoding="utf-8").replace("*", "").split())
    assert TITLE in text, f"{name} does not name the dissertation ({TITLE})"
    first_seed = re.search(r"\bseed\b", text)
    if first_seed is not None:
        # the title within the paragraph of the first mention (a few hundred characters on) at the latest
        assert text.index(TITLE) < first_seed.start() + 400, f"{name}: the seed is mentioned before it is cited"


# -- one value for the plate modulus of Table 5.2's optimum --------------------------------------------

_MODULUS = re.compile(r"(?<![\d.])(7\d\d)(?:\s*GPa|e9\b)")


@pytest.fixture(scope="module")
def plate_modulus_gpa() -> int:
    """E (GPa, three digits) of the Table 5.1 plate (semi-ellipse R = 51.9 mm, c̄ = 18.26 mm, 41 µm,
    ρ = 1200 kg/m³, ν = 0, Argyris h = 1 mm) whose first mode is Table 5.2's 84.6 Hz: ω ∝ √E."""
    from flapopt.fem.plate import modal_analysis
    from flapopt.model.wing import SemiEllipse

    r = modal_analysis(SemiEllipse.from_mean_chord(51.9e-3, 18.26e-3), thickness=41e-6, density=1200.0,
                       youngs_modulus=1e9, poisson_ratio=0.0, n_modes=1, mesh_size=1e-3, element="argyris")
    E = 1e9 * (2 * math.pi * 84.6 / r.natural_frequency[0]) ** 2
    assert 5e11 < E < 1e12  # the finding itself: far above any membrane material (cuticle 1-20 GPa)
    return round(E / 1e9)


def _mentions() -> dict[str, list[int]]:
    out = {}
    for page in PAGES:
        values = [int(m.group(1)) for m in _MODULUS.finditer(page.read_text(encoding="utf-8"))]
        if values:
            out[_rel(page)] = values
    return out


MENTIONS = _mentions()


def test_the_plate_modulus_is_reported_on_the_pages_that_discuss_it():
    assert {"docs/fem.md", "docs/validation.md", "docs/conventions.md"} <= set(MENTIONS), MENTIONS


@pytest.mark.parametrize("name", sorted(MENTIONS))
def test_every_page_gives_the_computed_plate_modulus(name, plate_modulus_gpa):
    assert set(MENTIONS[name]) == {plate_modulus_gpa}, \
        f"{name} gives {sorted(set(MENTIONS[name]))} GPa; the plate FE gives {plate_modulus_gpa} GPa"


# -- how to build the docs -----------------------------------------------------------------------------

def test_building_the_docs_names_commands_that_exist():
    text = (DOCS / "developer.md").read_text(encoding="utf-8")
    section = text.split("### Building the docs", 1)[1].split("\n#", 1)[0]
    assert ".venv/bin/mkdocs build --strict" in section and ".venv/bin/mkdocs serve" in section
    extras = re.findall(r"-e '\.\[(\w+)\]'", section)
    assert extras, "the section installs no extra"
    declared = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["optional-dependencies"]
    for extra in extras:
        assert extra in declared, f"pyproject.toml has no extra {extra!r}"
        names = {re.split(r"[\[<>=~ ]", d, maxsplit=1)[0] for d in declared[extra]}
        assert {"mkdocs", "mkdocstrings"} <= names, (extra, names)
    assert (ROOT / "mkdocs.yml").is_file() and "strict: true" in (ROOT / "mkdocs.yml").read_text()

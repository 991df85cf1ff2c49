"""Every shell command in README.md and docs/*.md works as written on a fresh clone.

The commands are read from the fenced code blocks (```bash and plain ```) of the pages: every line
starting with ``flapopt ``, ``python problems/`` or ``.venv/bin/`` (a trailing ``\\`` continues it).
Each one is checked against its program's ``--help`` (the program and subcommand exist, every option it
uses is listed there), and the cheap ones run as written — from a fresh folder holding only ``.venv``
and ``problems`` (as links to the clone's), so nothing is written into the clone — and must exit 0.
The two install commands that open the README (``python3 -m venv …``) are not taken: .ci/run runs
the second, tests/test_readme.py checks both. The long ones are skipped, each with its reason in
:data:`LONG`; a synopsis line (``[--opt]``, ``SPEC.toml``, ``DIR``) is only checked against ``--help``.
"""

from __future__ import annotations

import functools
import pathlib
import re
import shlex
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
VENV = ROOT / ".venv" / "bin"
STARTS = ("flapopt ", "python problems/", ".venv/bin/")

LONG = {
    r"flapopt reproduce( --json)?$": "the full reproduction is long (docs/performance.md, Study speed)",
    r"reproduce --fast": "the fast reproduction takes minutes (docs/performance.md)",
    r"problems/passive_pitch\.py": "the passive-pitch study takes minutes (constrained solves)",
    r"problems/actuator_codesign\.py": "the actuator co-design takes about a minute and a half",
    r"stage design": "the two-axis stage design takes about 15 s",
    r"--dask-local": "starting a Dask cluster takes longer than the batch it runs",
    r"batch spec\.toml": "an example with the reader's own spec file (spec.toml); the README's batch with the "
                          "shipped spec runs here",
    r"python benchmarks/": "a benchmark runs for minutes and prints ratios measured in its own run (run by hand)",
}
"""Commands (a regular expression searched in their text) that are not run here, and why; each is
still checked against its --help."""

REDUCED = {"--store results/hover.sqlite": ["--max-cases", "2", "--workers", "1", "--no-progress"]}
"""Commands run as written plus these options (fewer cases of the same batch, same store)."""

_PLACEHOLDER = re.compile(r"^[A-Z][A-Z0-9_]*(\.[a-z]+)?$")


def _shell_blocks(text: str) -> list[str]:
    """The bodies of the ```bash / ```sh / plain ``` blocks of a Markdown page."""
    blocks, body, kind = [], None, None
    for line in text.splitlines(keepends=True):
        fence = re.match(r"^\s*```\s*([\w+-]*)", line)
        if body is None and fence:
            body, kind = [], fence.group(1)
        elif body is not None and fence and not fence.group(1):
            if kind in ("", "bash", "sh", "shell", "console"):
                blocks.append("".join(body))
            body = None
        elif body is not None:
            body.append(line)
    return blocks


def _commands() -> list[tuple[str, str]]:
    """(page, command) for every documented command, in page order."""
    found = []
    for page in PAGES:
        for block in _shell_blocks(page.read_text(encoding="utf-8")):
            for line in block.replace("\\\n", " ").splitlines():
                line = line.strip()
                if not line.startswith(STARTS):
                    continue
                words = line.split()
                if len(words) > 1 and words[1].endswith(":"):  # an error message shown, not a command
                    continue
                command = re.sub(r"\s+#.*$", "", line).strip()  # the comment after the command
                found.append((str(page.relative_to(ROOT)), " ".join(command.split())))
    return found


COMMANDS = _commands()


def _is_synopsis(command: str) -> bool:
    words = shlex.split(command.replace("[", " [ ").replace("|", " | "))
    return any(w in ("[", "|", "...") or _PLACEHOLDER.match(w) for w in words[1:])


def _program(command: str) -> tuple[list[str], list[str]]:
    """(the program and its subcommands, the rest) of ``command``, the program made a venv path."""
    words = shlex.split(re.sub(r"\[|\]|\|", " ", command))
    head = words[0]
    if head in ("flapopt", ".venv/bin/flapopt"):
        prog = [str(VENV / "flapopt")]
        rest = words[1:]
        while rest and not rest[0].startswith("-") and _is_subcommand(tuple(w for w in prog[1:]), rest[0]):
            prog.append(rest.pop(0))
        return prog, rest
    if head in ("python", ".venv/bin/python", "python3"):
        return [str(VENV / "python"), words[1]], words[2:]
    raise AssertionError(f"unknown program in a documented command: {command!r}")


def _is_subcommand(parents: tuple[str, ...], word: str) -> bool:
    return word in _subcommands(parents)


@functools.cache
def _subcommands(parents: tuple[str, ...]) -> frozenset[str]:
    """The subcommands ``flapopt PARENTS --help`` lists under its positional arguments."""
    text = _help((str(VENV / "flapopt"), *parents))
    section = text.split("positional arguments:", 1)[-1].split("options:", 1)[0] if "positional" in text else ""
    return frozenset(re.findall(r"^    ([a-z][\w-]*)(?:\s|$)", section, re.M))


@functools.cache
def _help(prog: tuple[str, ...]) -> str:
    p = subprocess.run([*prog, "--help"], capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert p.returncode == 0, f"{' '.join(prog)} --help: exit {p.returncode}: {p.stderr[-400:]}"
    return p.stdout


def test_the_pages_document_commands():
    pages = {page for page, _ in COMMANDS}
    assert {"README.md", "docs/getting-started.md", "docs/reproduction.md"} <= pages, pages
    assert len(COMMANDS) >= 15


@pytest.mark.parametrize("page, command", COMMANDS, ids=[f"{p}:{c[:60]}" for p, c in COMMANDS])
def test_the_options_of_every_documented_command_exist(page, command):
    prog, rest = _program(command)
    if prog[0].endswith("flapopt") and _subcommands(tuple(prog[1:])) and rest and not rest[0].startswith("-"):
        pytest.fail(f"{page}: {command!r}: {rest[0]!r} is not a command of `{' '.join(['flapopt', *prog[1:]])}`")
    text = _help(tuple(prog))
    for word in rest:
        option = word.split("=", 1)[0]
        if option.startswith("--"):
            assert re.search(rf"(?<![\w-]){re.escape(option)}(?![\w-])", text), \
                f"{page}: {command!r} uses {option}, which `{' '.join(prog[1:]) or prog[0]} --help` does not list"


@pytest.mark.parametrize("page, command", COMMANDS, ids=[f"{p}:{c[:60]}" for p, c in COMMANDS])
def test_every_documented_command_runs_as_written(page, command):
    assert command.startswith((".venv/bin/", "python3 -m venv")), \
        f"{page}: {command!r} is not found on a fresh clone (write .venv/bin/{command.split()[0]})"


def _run(command: str, cwd: pathlib.Path):
    extra = next((opts for key, opts in REDUCED.items() if key in command), [])
    p = subprocess.run([*shlex.split(command), *extra], capture_output=True, text=True, cwd=cwd, timeout=300)
    assert p.returncode == 0, f"{command!r}: exit {p.returncode}: {p.stderr[-600:]}"
    assert "Traceback" not in p.stderr
    return p


def _runnable() -> list[tuple[str, str]]:
    return [(page, c) for page, c in COMMANDS if c.startswith(".venv/bin/") and not _is_synopsis(c)]


@pytest.fixture(scope="module")
def clone(tmp_path_factory):
    """A fresh folder with the clone's .venv and problems/ (links): what a command writes lands here."""
    d = tmp_path_factory.mktemp("clone")
    (d / ".venv").symlink_to(ROOT / ".venv")
    (d / "problems").symlink_to(ROOT / "problems")
    return d


@pytest.mark.parametrize("page, command", _runnable(), ids=[f"{p}:{c[:60]}" for p, c in _runnable()])
def test_the_cheap_documented_commands_exit_0(page, command, clone):
    reason = next((why for key, why in LONG.items() if re.search(key, command)), None)
    if reason is not None:
        pytest.skip(reason)
    p = _run(command, clone)
    if "--json" in command:
        import json

        json.loads(p.stdout)  # stdout is the JSON alone (progress, if any, on stderr)
    if "--version" in command:
        assert p.stdout.startswith("flapopt ") and "casadi" in p.stdout and "ipopt" in p.stdout
    if "--csv" in command:
        csv = clone / shlex.split(command)[shlex.split(command).index("--csv") + 1]
        assert csv.read_text().count("\n") >= 2  # a header and the rows the batch above stored


def test_the_long_commands_are_documented_ones():
    """Every reason in LONG / REDUCED belongs to a documented command (no stale exemption)."""
    for key in LONG:
        assert any(re.search(key, c) for _, c in COMMANDS), f"no documented command matches {key!r}"
    for key in REDUCED:
        assert any(key in c for _, c in COMMANDS), f"no documented command contains {key!r}"

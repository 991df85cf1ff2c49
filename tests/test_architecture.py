"""The package tree is the architecture: imports flow one way (contracts in pyproject.toml)."""

import pathlib
import re
import shutil
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]


def test_import_contracts_are_kept():
    exe = pathlib.Path(sys.executable).parent / "lint-imports"
    cmd = [str(exe)] if exe.exists() else [shutil.which("lint-imports")]
    res = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-2000:]
    assert "0 broken" in res.stdout


def test_ocp_layer_imports_no_physics():
    # belt and braces for the one rule the OCP layer's users rely on, independent of import-linter
    pattern = re.compile(r"^\s*(from|import)\s+flapopt\.(model|fem|analysis|design|batch|stage|studies)\b", re.M)
    for path in (ROOT / "flapopt" / "ocp").glob("*.py"):
        hit = pattern.search(path.read_text())
        assert hit is None, f"{path.name} imports {hit.group(0).strip()}"

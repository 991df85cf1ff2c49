"""The package tree is the architecture: imports flow one way (contracts in pyproject.toml)."""

import pathlib
import re
import shutil
import subprocess
import sys
import tomllib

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


def _layer_modules(contract: dict) -> set[str]:
    """The modules a layers contract names (``a | b`` and ``a : b`` rows split)."""
    return {name.strip() for row in contract["layers"] for name in re.split(r"[|:]", row)}


def test_the_model_contract_names_every_model_module():
    # a model module left out of the layers is checked by nothing: it may import anything of the model
    with open(ROOT / "pyproject.toml", "rb") as f:
        contracts = tomllib.load(f)["tool"]["importlinter"]["contracts"]
    model = [c for c in contracts if c["type"] == "layers"
             and any(m.startswith("flapopt.model.") for m in _layer_modules(c))]
    assert len(model) == 1, [c["name"] for c in model]
    named = _layer_modules(model[0])
    present = {f"flapopt.model.{p.stem}" for p in (ROOT / "flapopt" / "model").glob("*.py") if p.stem != "__init__"}
    assert not present - named, f"modules of flapopt.model missing from {model[0]['name']!r}: {sorted(present - named)}"
    assert not named - present, f"the contract names modules that do not exist: {sorted(named - present)}"

"""`make lint` stays a real check: ruff and mypy both run (and CI runs them before the tests),
the pydantic plugin is on, and no check is switched off globally: missing imports are ignored
only, module by module, for libraries that ship no types (no ``py.typed``)."""

from __future__ import annotations

import importlib.util
import re
import tomllib
from pathlib import Path

from .conftest import ROOT


def _mypy() -> dict:
    return tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["mypy"]


def test_mypy_config_has_the_plugin_and_no_global_switch_off():
    cfg = _mypy()
    assert "pydantic.mypy" in cfg["plugins"]
    for key in ("ignore_missing_imports", "disable_error_code", "ignore_errors",
                "follow_imports"):
        assert key not in cfg, f"[tool.mypy] {key} weakens the check for every module"
    for o in cfg.get("overrides", []):
        assert set(o) <= {"module", "ignore_missing_imports"}, o
        assert not any(m.startswith("dlonid") for m in o["module"]), o


def test_missing_imports_are_ignored_only_for_untyped_libraries():
    for o in _mypy().get("overrides", []):
        for module in o["module"]:
            top = module.split(".")[0]
            spec = importlib.util.find_spec(top)
            assert spec is not None, f"{module}: not installed, drop it from the overrides"
            if spec.submodule_search_locations:  # a package (not pybullet's extension module)
                folder = Path(next(iter(spec.submodule_search_locations)))
                assert not (folder / "py.typed").exists(), \
                    f"{top} is typed (py.typed): check it instead of ignoring it"


def test_make_lint_runs_ruff_and_mypy_and_ci_runs_it_before_the_tests():
    make = (ROOT / "Makefile").read_text()
    recipe = re.search(r"^lint:.*\n((?:\t.*\n)+)", make, re.M)
    assert recipe is not None
    assert "ruff check" in recipe.group(1) and "mypy dlonid" in recipe.group(1)
    ci = [ln.strip() for ln in (ROOT / ".ci" / "run").read_text().splitlines()]
    assert "set -euo pipefail" in ci  # a failing `make lint` stops CI
    assert ci.index("make lint") < ci.index("make test")

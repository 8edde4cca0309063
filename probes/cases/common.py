"""Inputs shared by the cases: the shipped configs as data, and writers of altered copies."""

from __future__ import annotations

import copy
from collections.abc import Callable
from typing import Any

import yaml

from probes.harness import PROBE_STUDY, REPO, Sandbox

S = ["--study", "probe", "--workdir", "work"]
#: run-install settings that end a run after a few steps (the name probes need a run file,
#: not an installation).
QUICK_INSTALL = ["--set", "install.N_bar=5", "--set", "install.max_tms=1"]


def load(rel: str) -> dict[str, Any]:
    """A shipped config (``dlonid/configs/<rel>``) as data."""
    return yaml.safe_load((REPO / "dlonid" / "configs" / rel).read_text())


def study_data() -> dict[str, Any]:
    """The probe study as data."""
    return yaml.safe_load(PROBE_STUDY)


def dump(data: Any) -> str:
    """YAML text of ``data`` (unicode kept)."""
    return yaml.safe_dump(data, allow_unicode=True, sort_keys=False)


def altered(base: dict[str, Any], change: Callable[[dict[str, Any]], None]) -> dict[str, Any]:
    """A deep copy of ``base`` after ``change(copy)``."""
    d = copy.deepcopy(base)
    change(d)
    return d


def write_study(sb: Sandbox, change: Callable[[dict], None], name: str = "bad") -> str:
    """configs/study/<name>.yaml: the probe study after ``change``; returns ``name``."""
    sb.write(f"configs/study/{name}.yaml", dump(altered(study_data(), change)))
    return name


def write_dlon(sb: Sandbox, change: Callable[[dict], None], name: str = "bad") -> str:
    """configs/dlon/<name>.yaml: paper3 after ``change``; returns its path (relative)."""
    sb.write(f"configs/dlon/{name}.yaml", dump(altered(load("dlon/paper3.yaml"), change)))
    return f"configs/dlon/{name}.yaml"


def write_problem(sb: Sandbox, change: Callable[[dict], None], name: str = "bad") -> str:
    """configs/problems/<name>.yaml: tiny after ``change``; returns its path (relative)."""
    sb.write(f"configs/problems/{name}.yaml", dump(altered(load("problems/tiny.yaml"), change)))
    return f"configs/problems/{name}.yaml"


def setter(path: str, value: Any) -> Callable[[dict], None]:
    """A change setting the dotted ``path`` (creating mappings on the way) to ``value``."""
    def change(d: dict) -> None:
        *parents, leaf = path.split(".")
        for k in parents:
            d = d.setdefault(k, {}) if isinstance(d, dict) else d[int(k)]
        if isinstance(d, list):
            d[int(leaf)] = value
        else:
            d[leaf] = value
    return change

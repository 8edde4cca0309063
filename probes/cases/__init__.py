"""The probe cases, one module per group; ``all_probes()`` lists them in a fixed order."""

from __future__ import annotations

import importlib

from probes.harness import Probe

#: Group modules, in run order (cheap groups first, signals and concurrency last).
GROUPS = ("names", "paths", "configs", "sets", "datasets", "artifacts", "geometry", "report",
          "misc", "limits", "links", "calibrate", "logs", "suite", "robustness", "signals",
          "concurrency")


def all_probes() -> list[Probe]:
    """Every probe, group by group, in a deterministic order."""
    out: list[Probe] = []
    for g in GROUPS:
        mod = importlib.import_module(f"probes.cases.{g}")
        out += mod.probes()
    ids = [p.id for p in out]
    dup = {i for i in ids if ids.count(i) > 1}
    if dup:
        raise ValueError(f"duplicate probe ids: {sorted(dup)}")
    return out

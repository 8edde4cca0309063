"""bench/bench_sim.py --breakdown: the full step's parts on the study's own DLON."""

from __future__ import annotations

import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "bench"))
import bench_sim  # noqa: E402

from dlonid.config import load_study  # noqa: E402


def test_breakdown_times_every_part_and_derives_the_floor() -> None:
    res = bench_sim.breakdown(load_study("paper"), 16, 1, time.perf_counter)
    parts = ("joint_read", "torque_write", "terminal_drag", "torque_arithmetic",
             "divergence_check", "observe_every_8th")
    assert all(res[k] > 0 for k in ("bare", "full", *parts))  # paper3_swivel has terminal drag
    assert res["parts"] == sum(res[k] for k in parts)
    assert res["floor"] == 1 + res["parts"] / res["bare"]
    assert res["full_over_bare"] == res["full"] / res["bare"]

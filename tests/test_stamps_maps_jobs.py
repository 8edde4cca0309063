"""fit-maps' stage part: jobs 1 and 2 give the same trials, so the same stamp; 3 does not."""

from __future__ import annotations

import copy

from dlonid.config import load_study
from dlonid.stamps import config_part


def _part(jobs: int) -> dict:
    resolved = copy.deepcopy(load_study("smoke").resolved())
    resolved["maps"]["jobs"] = jobs
    return config_part(resolved, "fit-maps")


def test_maps_jobs_1_and_2_share_the_stage_part_and_3_does_not() -> None:
    assert _part(1) == _part(2)
    assert _part(3) != _part(1)
    assert _part(3)["maps"]["jobs"] == 3

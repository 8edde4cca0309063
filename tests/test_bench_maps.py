"""bench/bench_maps.py --compare --against study --candidate: the candidate's maps settings."""

from __future__ import annotations

import copy
import sys
from pathlib import Path

import pytest
from pydantic import ValidationError

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "bench"))
from _maps_compare import candidate_config  # noqa: E402

from dlonid.config import load_study  # noqa: E402


def test_candidate_changes_only_the_given_keys_nested_included() -> None:
    base = load_study("paper").config.maps.model_dump()
    before = copy.deepcopy(base)
    got = candidate_config(base, {"train_stride": 20, "search.width": [32, 96]})
    assert got.train_stride == 20 and list(got.search.width) == [32, 96]
    rest = got.model_dump()
    rest["train_stride"], rest["search"]["width"] = base["train_stride"], base["search"]["width"]
    assert rest == base
    assert base == before  # the input is not changed in place


def test_candidate_rejects_unknown_keys() -> None:
    base = load_study("paper").config.maps.model_dump()
    with pytest.raises(ValidationError):
        candidate_config(base, {"no_such_setting": 1})

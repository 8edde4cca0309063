"""The Make pipeline's config parts and stamps (`dlonid config-hash`)."""

from __future__ import annotations

import json
import os

import yaml
from click.testing import CliRunner

from dlonid.cli import cli
from dlonid.config import load_study
from dlonid.stamps import STAGE_NAMES, part_sha256, recorded_part_sha256, write_stamps

from .conftest import CONFIGS
from .test_report import write_study


def hashes(path):
    study = load_study(path)
    return {s: part_sha256(study, s) for s in STAGE_NAMES}


def changed(a, b):
    return sorted(s for s in STAGE_NAMES if a[s] != b[s])


def test_each_setting_changes_exactly_its_stages(tmp_path):
    base = hashes(write_study(tmp_path / "a"))
    assert len(set(base.values())) == len(STAGE_NAMES)
    cases = {
        ("maps.n_trials", 7): ["fit-maps"],
        ("sindy.degree", 3): ["fit-sindy"],
        ("composite.horizon_s", 2.0): ["eval-composite"],
        ("install.N_bar", 50): ["run-install"],
        ("collect.n_trajectories", 9): ["collect"],
        ("collect.jobs", 2): [],                     # collect does not depend on --jobs
        ("install.jobs", 2): [],                     # nor run-install's runs (install_key)
        ("maps.jobs", 2): [],                        # ĥ and Ĥ at once: the same trials
        ("description", "another"): [],
        ("seed", 5): ["collect", "fit-maps", "fit-sindy", "run-install"],
        ("sim.hold_lead", 4.0): ["collect", "run-install"],
    }
    for (key, value), stages in cases.items():
        other = hashes(write_study(tmp_path / key, **{key: value}))
        assert changed(base, other) == stages, key


def test_dlon_and_problem_files_are_covered(tmp_path):
    study = write_study(tmp_path)
    dlon = yaml.safe_load((CONFIGS / "dlon" / "paper3.yaml").read_text())
    (tmp_path / "d.yaml").write_text(yaml.safe_dump(dlon))
    d = yaml.safe_load(study.read_text())
    d["dlon"] = "d.yaml"
    study.write_text(yaml.safe_dump(d))
    base = hashes(study)
    (tmp_path / "d.yaml").write_text("# a comment changes nothing\n" + yaml.safe_dump(dlon))
    assert changed(base, hashes(study)) == []
    dlon["branches"][0]["length"] = 0.31
    (tmp_path / "d.yaml").write_text(yaml.safe_dump(dlon))
    assert changed(base, hashes(study)) == ["collect"]
    p = yaml.safe_load((tmp_path / "tinyp.yaml").read_text())
    p["r_eps"] = 0.02
    (tmp_path / "tinyp.yaml").write_text(yaml.safe_dump(p))
    after = hashes(study)
    assert changed(base, after) == ["collect", "run-install"]
    (tmp_path / "tinyp.yaml").write_text("not: [valid")  # a broken problem still hashes
    assert changed(after, hashes(study)) == ["run-install"]


def test_stamps_change_only_with_the_config_and_adopt_matching_outputs(tmp_path):
    path = write_study(tmp_path / "s")
    study = load_study(path)
    w = tmp_path / "w"
    # fit-sindy's output records the same config: adopted (dated to the epoch, no re-run);
    # fit-maps' records another seed: changed.
    for stage, cfg in (("sindy", study.resolved()), ("maps", {**study.resolved(), "seed": 9})):
        (w / stage).mkdir(parents=True)
        (w / stage / "metrics.json").write_text(json.dumps({"provenance": {"config": cfg}}))
    assert recorded_part_sha256(w, "fit-sindy") == part_sha256(study, "fit-sindy")
    status = write_stamps(study, w)
    assert status == {"collect": "changed", "fit-maps": "changed", "fit-sindy": "adopted",
                      "eval-composite": "changed", "run-install": "changed"}
    stamps = w / ".stamps"
    assert os.stat(stamps / "fit-sindy.sha256").st_mtime == 0
    assert (stamps / "fit-maps.sha256").read_text().strip() == part_sha256(study, "fit-maps")
    before = {p.name: os.stat(p).st_mtime_ns for p in stamps.iterdir()}
    assert set(write_stamps(study, w).values()) == {"unchanged"}
    assert {p.name: os.stat(p).st_mtime_ns for p in stamps.iterdir()} == before
    path2 = write_study(tmp_path / "s", **{"composite.horizon_s": 2.0})
    status = write_stamps(load_study(path2), w)
    assert [k for k, v in status.items() if v != "unchanged"] == ["eval-composite"]


def test_config_hash_command(tmp_path):
    path = write_study(tmp_path)
    r = CliRunner().invoke(cli, ["config-hash", "--study", str(path), "--stage", "fit-maps"])
    assert r.exit_code == 0
    assert r.output.split() == ["fit-maps", part_sha256(load_study(path), "fit-maps")]
    r = CliRunner().invoke(cli, ["config-hash", "--study", str(path), "--workdir",
                                 str(tmp_path / "w"), "--write-stamps"])
    assert r.exit_code == 0
    assert sorted(p.name for p in (tmp_path / "w" / ".stamps").iterdir()) == sorted(
        [f"{s}.sha256" for s in STAGE_NAMES] + ["needs.mk"])
    bad = write_study(tmp_path / "bad", **{"maps.n_trails": 3})
    r = CliRunner().invoke(cli, ["config-hash", "--study", str(bad)])
    assert r.exit_code == 2 and "maps.n_trails" in r.output and "Traceback" not in r.output

"""Issue #17, the input and path half: one focused test per fixed case.

Names that become file names are validated where configs are loaded; output paths stay inside
their folder; SQLite URLs survive any legal work directory; bad dataset attributes, file-system
problems, binary configs, absurd sizes and bad ``--set`` keys are exit 2 with one message; an
obstacle over a terminal cube's corner is refused; "re-create it with" names the --workdir.
"""

from __future__ import annotations

import math
import os
import shutil
import time
from pathlib import Path

import h5py
import numpy as np
import pytest
import yaml
from click.testing import CliRunner

from dlonid.cli import cli
from dlonid.config import (
    DlonConfig,
    ProblemConfig,
    StudyConfig,
    load_dlon,
    load_model,
    load_study,
)
from dlonid.dataset import read_dataset
from dlonid.errors import ConfigError, DataError, InputError
from dlonid.paths import check_output_dir, check_sqlite, safe_child, sqlite_url
from dlonid.sim.model import build_model, forward_kinematics
from dlonid.sim.scene import check_problem, circle_rect_distance

from .conftest import CONFIGS, write_study

BAD_NAMES = ["../evil", "a/b", "ny.rigid", ".", "..", "", " x", "x y", "é", "-x", "a" * 65]
SPECIAL_DIRS = ["w?x", "w%x", "w%3Fx", "w#x", "w x", "wü日"]


def run(*args):
    return CliRunner().invoke(cli, [str(a) for a in args])


def refused(r, *needles: str) -> str:
    """Exit 2, one message (no traceback) naming every needle."""
    assert r.exit_code == 2, (r.exit_code, r.output, r.exception)
    assert r.exception is None or isinstance(r.exception, SystemExit), r.exception
    assert "Traceback" not in r.output and r.output.count("dlonid: error") == 1, r.output
    for n in needles:
        assert n in r.output, (n, r.output)
    return r.output


def files(folder: Path) -> set[Path]:
    return {p for p in folder.rglob("*")}


# ----------------------------------------------------------------------------- item 1: names
@pytest.mark.parametrize("name", BAD_NAMES)
@pytest.mark.parametrize("model,src", [(StudyConfig, "study/smoke.yaml"),
                                       (DlonConfig, "dlon/paper3.yaml"),
                                       (ProblemConfig, "problems/tiny.yaml")])
def test_config_names_are_validated_naming_file_and_field(tmp_path, model, src, name):
    data = yaml.safe_load((CONFIGS / src).read_text())
    data["name"] = name
    p = tmp_path / "c.yaml"
    p.write_text(yaml.safe_dump(data))
    with pytest.raises(ConfigError) as e:
        load_model(p, model)
    assert str(p) in str(e.value) and "  name:" in str(e.value)


def test_safe_child_and_output_dir(tmp_path):
    assert safe_child(tmp_path, "a.h5") == tmp_path / "a.h5"
    for bad in ("../a.h5", "a/b.h5", "..", ".", "", "/etc/x"):
        with pytest.raises(InputError, match="would not stay inside"):
            safe_child(tmp_path, bad)
    (tmp_path / "f").write_text("x")
    for bad in (tmp_path / "f", tmp_path / "f" / "sub" / "deeper"):
        with pytest.raises(InputError, match="file"):
            check_output_dir(bad)
    assert check_output_dir(tmp_path / "new" / "dir") == tmp_path / "new" / "dir"
    assert not (tmp_path / "new").exists()


def test_run_install_refuses_a_problem_name_that_leaves_the_workdir(tmp_path):
    problem = yaml.safe_load((CONFIGS / "problems" / "tiny.yaml").read_text())
    problem["name"] = "../../escaped"
    (tmp_path / "evil.yaml").write_text(yaml.safe_dump(problem))
    study = write_study(tmp_path, name="ev")
    sandbox = files(tmp_path)
    r = run("run-install", "--study", study, "--workdir", tmp_path / "w", "--problem",
            tmp_path / "evil.yaml")
    refused(r, "evil.yaml", "name")
    assert files(tmp_path) == sandbox


def test_show_default_output_is_built_from_the_config_name(tmp_path, monkeypatch):
    dlon = yaml.safe_load((CONFIGS / "dlon" / "paper3.yaml").read_text())
    dlon["name"] = "../../outside"
    (tmp_path / "d.yaml").write_text(yaml.safe_dump(dlon))
    monkeypatch.chdir(tmp_path)
    refused(run("show", "--dlon", tmp_path / "d.yaml"), "d.yaml", "name")
    assert files(tmp_path) == {tmp_path / "d.yaml"}
    r = run("show", "--study", CONFIGS / "study" / "smoke.yaml")
    assert r.exit_code == 0, r.output
    assert (tmp_path / "reports" / "show" / "smoke.png").is_file()


# ----------------------------------------------------------------------------- item 2: SQLite
@pytest.mark.parametrize("sub", SPECIAL_DIRS)
def test_sqlite_url_keeps_the_database_in_its_folder(tmp_path, sub):
    import optuna

    folder = tmp_path / sub
    folder.mkdir()
    st = optuna.storages.RDBStorage(sqlite_url(folder / "optuna.db"))
    optuna.create_study(storage=st, study_name="s")
    assert (folder / "optuna.db").is_file()
    assert files(tmp_path) == {folder, folder / "optuna.db"}
    check_sqlite(folder / "optuna.db", "x")


def test_a_storage_left_with_a_hot_journal_by_kill9_is_readable(tmp_path):
    """A writer killed mid-transaction (kill -9; the probe sig-fit-maps-kill9 hit it) leaves
    ``optuna.db-journal``: the check must roll it back and accept the storage, not call it
    "not a readable Optuna database (attempt to write a readonly database)"."""
    import subprocess
    import sys

    import optuna

    db = tmp_path / "optuna.db"
    optuna.create_study(storage=optuna.storages.RDBStorage(sqlite_url(db)), study_name="s")
    writer = ("import os, signal, sqlite3, sys\n"
              "con = sqlite3.connect(sys.argv[1], isolation_level=None)\n"
              "con.execute('PRAGMA cache_size=1')\n"  # spill to the file: the journal is hot
              "con.execute('BEGIN IMMEDIATE')\n"
              "con.execute(\"UPDATE studies SET study_name = 'x'\")\n"
              "con.executemany('INSERT INTO studies (study_id, study_name) VALUES (?, ?)',\n"
              "                ((i, f'n{i}' + 'v' * 400) for i in range(100, 400)))\n"
              "os.kill(os.getpid(), signal.SIGKILL)\n")
    subprocess.run([sys.executable, "-c", writer, str(db)], check=False)
    assert (tmp_path / "optuna.db-journal").exists()
    check_sqlite(db, "x")  # rolled back, accepted
    names = optuna.get_all_study_names(optuna.storages.RDBStorage(sqlite_url(db)))
    assert names == ["s"]  # the killed transaction left nothing


@pytest.mark.parametrize("sub", ["w?%# ü"])
def test_fit_sindy_and_fit_maps_in_a_workdir_with_special_characters(tmp_path, smoke_dataset,
                                                                       sub):
    w = tmp_path / sub
    w.mkdir()
    shutil.copy(smoke_dataset, w / "dataset.h5")
    smoke = CONFIGS / "study" / "smoke.yaml"
    r = run("-q", "fit-sindy", "--study", smoke, "--workdir", w, "--trials", 2)
    assert r.exit_code == 0, r.output
    r = run("-q", "fit-maps", "--study", smoke, "--workdir", w, "--trials", 1,
            "--set", "maps.max_epochs=2")
    assert r.exit_code == 0, r.output
    assert (w / "sindy" / "optuna.db").is_file() and (w / "maps" / "optuna.db").is_file()
    assert {p.name for p in tmp_path.iterdir()} == {sub}


def _foreign_db(path: Path) -> None:
    """Another program's SQLite database, with a table that Optuna's also has."""
    import sqlite3

    with sqlite3.connect(path) as con:
        con.execute("create table studies (x text)")
        con.execute("insert into studies values ('not optuna')")
    con.close()


@pytest.mark.parametrize("foreign", [False, True])
@pytest.mark.parametrize("stage", ["fit-sindy", "fit-maps"])
def test_a_corrupt_optuna_db_is_exit_2_saying_to_delete_it(tmp_path, smoke_dataset, stage,
                                                           foreign):
    w = tmp_path / "w"
    sub = w / ("sindy" if stage == "fit-sindy" else "maps")
    sub.mkdir(parents=True)
    shutil.copy(smoke_dataset, w / "dataset.h5")
    if foreign:
        _foreign_db(sub / "optuna.db")
    else:
        (sub / "optuna.db").write_bytes(b"this is not a database" * 100)
    before = files(w)
    out = refused(run(stage, "--study", CONFIGS / "study" / "smoke.yaml", "--workdir", w),
                  str(sub / "optuna.db"), "delete it", f"--workdir {w}")
    assert stage in out
    assert files(w) == before


@pytest.mark.parametrize("stage", ["fit-sindy", "fit-maps", "calibrate"])
def test_an_optuna_db_linked_out_of_the_workdir_is_refused(tmp_path, smoke_dataset, stage):
    # SQLite writes through a symbolic link: the study (and its journal) would land outside
    w, outside = tmp_path / "w", tmp_path / "outside"
    sub = w / {"fit-sindy": "sindy", "fit-maps": "maps", "calibrate": "calibrate"}[stage]
    sub.mkdir(parents=True)
    outside.mkdir()
    shutil.copy(smoke_dataset, w / "dataset.h5")
    (sub / "optuna.db").symlink_to(outside / "x.db")
    extra = ["--targets", "tiny"] if stage == "calibrate" else []
    refused(run(stage, "--study", CONFIGS / "study" / "smoke.yaml", "--workdir", w, *extra),
            str(sub / "optuna.db"), "symbolic link", "remove the link")
    assert not any(outside.iterdir())


SMOKE = CONFIGS / "study" / "smoke.yaml"
#: (command line after the work directory, the folder inside it made a link out)
LINKED_FOLDERS = [
    (["run-install", "--study", SMOKE, "--model", "rigid"], "install"),
    (["fit-maps", "--study", SMOKE, "--trials", "1"], "maps"),
    (["fit-sindy", "--study", SMOKE], "sindy"),
    (["eval-composite", "--study", SMOKE], "composite"),
    (["calibrate", "--study", SMOKE, "--targets", "tiny"], "calibrate"),
    (["config-hash", "--study", SMOKE, "--write-stamps"], ".stamps"),
    (["generate", "--suite", "tiny"], "cases"),
    (["benchmark", "--suite", "tiny", "--cases", "1"], "runs"),
    (["robustness", "--sweep", "tiny"], "runs"),
]


@pytest.mark.parametrize("args,sub", LINKED_FOLDERS, ids=[a[0] for a, _ in LINKED_FOLDERS])
def test_a_folder_linked_out_of_the_workdir_is_refused_and_nothing_written_through(
        tmp_path, smoke_dataset, args, sub):
    """Nothing a user names can make a stage write outside its work directory: a folder
    inside it that is a symbolic link out (it was written through) is exit 2 naming the link
    and its target, and the target stays empty. The work directory itself may be a link, and
    a link inside it that stays inside is followed."""
    w, outside = tmp_path / "w", tmp_path / "outside"
    w.mkdir()
    outside.mkdir()
    shutil.copy(smoke_dataset, w / "dataset.h5")
    (w / sub).symlink_to(outside)
    out = refused(run("-q", *args, "--workdir", w), str(w / sub), str(outside),
                  "symbolic link", "outside the work directory")
    assert "remove the link" in out
    assert not any(outside.iterdir())


def test_the_root_rule_of_check_inside_root(tmp_path):
    """The deepest root named decides: a work directory given as a link inside an earlier
    root (a second stage in one process) is its own root; a link inside it that leads out is
    refused by make_dir, naming the link; a path under no root is not checked."""
    from dlonid.paths import make_dir

    w, elsewhere = tmp_path / "w", tmp_path / "elsewhere"
    (elsewhere / "x").mkdir(parents=True)
    w.mkdir()
    (w / "sub").symlink_to(elsewhere)
    check_output_dir(w)
    with pytest.raises(InputError, match="sub: a symbolic link to .*elsewhere"):
        make_dir(w / "sub" / "runs")
    check_output_dir(w / "sub")  # named as a work directory: a root of its own
    assert make_dir(w / "sub" / "runs").is_dir()
    (w / "sub" / "in").symlink_to(elsewhere / "x")  # stays inside w/sub (its target)
    assert make_dir(w / "sub" / "in" / "y").is_dir()
    (tmp_path / "far").mkdir()
    (w / "sub" / "out").symlink_to(tmp_path / "far")  # leads out of w/sub
    with pytest.raises(InputError, match="out: a symbolic link"):
        make_dir(w / "sub" / "out" / "y")
    assert make_dir(tmp_path / "free" / "z").is_dir()


def test_a_workdir_that_is_a_link_and_links_inside_it_are_written_through(tmp_path,
                                                                        smoke_dataset):
    real, w = tmp_path / "real", tmp_path / "w"
    (real / "stamps-here").mkdir(parents=True)
    w.symlink_to(real)
    (real / ".stamps").symlink_to(real / "stamps-here")  # inside the work directory
    r = run("config-hash", "--study", SMOKE, "--workdir", w, "--write-stamps")
    assert r.exit_code == 0, r.output
    assert sorted(p.name for p in (real / "stamps-here").iterdir())


# ----------------------------------------------------------------------------- item 5: datasets
def _corrupt(src: Path, dst: Path, how: str) -> Path:
    shutil.copy(src, dst)
    with h5py.File(dst, "r+") as f:
        if how.startswith("attr:"):
            key, value = how[5:].split("=", 1)
            f.attrs[key] = yaml.safe_load(value)
        elif how == "y-group":
            del f["y"]
            f.create_group("y")
        elif how == "t-strings":
            n = f["t"].shape[0]
            del f["t"]
            f.create_dataset("t", data=np.array([b"s"] * n))
        elif how == "y-int":
            y = f["y"][()]
            del f["y"]
            f.create_dataset("y", data=y.astype(np.int64))
        elif how == "u-2d":
            u = f["u"][()]
            del f["u"]
            f.create_dataset("u", data=u[:, :, 0])
        elif how == "split-7":
            f["split"][0] = 7
        elif how == "t-int":  # 0, 0, ..., 1, 1, ...: not increasing
            t = f["t"][()]
            del f["t"]
            f.create_dataset("t", data=t.astype(np.int64))
    return dst


BAD_DATASETS = {
    "attr:held_terminal=a": "held_terminal", "attr:held_terminal=1.5": "held_terminal",
    "attr:held_terminal=9": "held_terminal", "attr:sample_rate_hz=0": "sample_rate_hz",
    "attr:sample_rate_hz=.inf": "sample_rate_hz", "attr:sample_rate_hz=fast": "sample_rate_hz",
    "attr:n_terminals=[1, 2]": "n_terminals", "attr:schema=[a, b]": "schema",
    "attr:output_names=7": "output_names", "y-group": "/y", "t-strings": "/t",
    "y-int": "/y", "u-2d": "/u", "split-7": "/split", "t-int": "/t is not strictly increasing",
}


@pytest.mark.parametrize("how", sorted(BAD_DATASETS))
def test_bad_dataset_attributes_and_arrays_are_data_errors(tmp_path, smoke_dataset, how):
    path = _corrupt(smoke_dataset, tmp_path / "d.h5", how)
    with pytest.raises(DataError) as e:
        read_dataset(path)
    assert str(path) in str(e.value) and BAD_DATASETS[how] in str(e.value)


@pytest.mark.parametrize("stage", ["fit-maps", "fit-sindy", "eval-composite"])
def test_a_bad_dataset_is_refused_before_any_stage_writes(tmp_path, smoke_dataset, stage):
    w = tmp_path / "w"
    w.mkdir()
    _corrupt(smoke_dataset, w / "dataset.h5", "attr:sample_rate_hz=0")
    before = files(w)
    refused(run(stage, "--study", CONFIGS / "study" / "smoke.yaml", "--workdir", w),
            "sample_rate_hz", f"dlonid collect --study {CONFIGS / 'study' / 'smoke.yaml'} "
            f"--workdir {w}")
    assert files(w) == before


# ----------------------------------------------------------------------------- item 5: files
@pytest.mark.parametrize("stage", ["collect", "fit-maps", "fit-sindy", "eval-composite",
                                   "run-install", "config-hash --write-stamps"])
def test_a_workdir_under_a_file_is_exit_2(tmp_path, stage):
    (tmp_path / "file").write_text("x")
    w = tmp_path / "file" / "w"
    refused(run(*stage.split(), "--study", CONFIGS / "study" / "smoke.yaml", "--workdir", w),
            str(w), "file")
    r = run(*stage.split(), "--study", CONFIGS / "study" / "smoke.yaml", "--workdir",
            tmp_path / "file")  # click's own check (a usage error), or ours
    assert r.exit_code == 2 and "Traceback" not in r.output and "is a file" in r.output


@pytest.mark.parametrize("cmd", [["report", "--study"], ["show", "--study"]])
def test_out_under_a_file_is_exit_2(tmp_path, cmd):
    (tmp_path / "file").write_text("x")
    out = tmp_path / "file" / "index.html"
    refused(run(*cmd, CONFIGS / "study" / "smoke.yaml", "--workdir", tmp_path / "w", "--out",
                out) if cmd[0] == "report" else
            run(*cmd, CONFIGS / "study" / "smoke.yaml", "--out", out), str(tmp_path / "file"))
    assert (tmp_path / "file").read_text() == "x"


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write anywhere")
def test_an_unwritable_workdir_is_exit_2(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        refused(run("collect", "--study", CONFIGS / "study" / "smoke.yaml", "--workdir",
                    ro / "w"), "not writable")
    finally:
        ro.chmod(0o700)


def test_a_binary_study_file_is_exit_2(tmp_path):
    p = tmp_path / "s.yaml"
    p.write_bytes(bytes(range(256)) * 4)
    refused(run("collect", "--study", p, "--workdir", tmp_path / "w"), str(p), "UTF-8")
    assert not (tmp_path / "w").exists()


def test_absurd_sizes_are_refused_with_the_estimate_before_allocating(tmp_path):
    study = write_study(tmp_path, name="big", duration_s=1e12)
    out = refused(run("collect", "--study", study, "--workdir", tmp_path / "w"),
                  str(study), "collect.duration_s", "GiB")
    assert "limit" in out
    assert not (tmp_path / "w").exists()


#: (command line, the field named): counts that loop (trials, epochs, solver iterations,
#: control steps, TMs) at 10^9-10^12, each once ran for days
ABSURD_COUNTS = [
    (["fit-maps", "--study", SMOKE, "--trials", "1000000000"], "maps.n_trials"),
    (["fit-sindy", "--study", SMOKE, "--trials", "1000000000"], "sindy.n_trials"),
    (["calibrate", "--study", SMOKE, "--targets", "tiny", "--trials", "1000000000"],
     "n_trials"),
    *[(["run-install", "--study", SMOKE, "--set", f"{key}=1000000000000"], key)
      for key in ("maps.max_epochs", "sindy.max_iter", "sindy.lasso_max_steps",
                  "install.N_bar", "install.max_tms", "install.mpc.max_iter",
                  "install.mpc.rti_cold_iters", "install.settle_max_s",
                  "install.release_max_s", "install.stall.window_s")],
]


@pytest.mark.parametrize("args,key", ABSURD_COUNTS, ids=[k for _, k in ABSURD_COUNTS])
def test_absurd_counts_are_refused_before_any_work(tmp_path, args, key):
    """``--trials 1000000000`` ran trial after trial (no allocation, but years of CPU); the
    other counts bound loops the same way. Each is exit 2 naming the field, saying it came
    from the command line, in well under a second, with nothing written."""
    t0 = time.process_time()
    out = refused(run(*args, "--workdir", tmp_path / "w"), f"{key}: Input should be less "
                  "than or equal to", "(set on the command line: ")
    assert time.process_time() - t0 < 5, out
    assert not (tmp_path / "w").exists()


@pytest.mark.parametrize("args", [["config-reference"], ["show", "--dlon", "paper3"]],
                         ids=["config-reference", "show"])
def test_an_out_in_a_folder_that_takes_no_files_is_exit_2(args):
    # os.access lets /proc pass; the temporary file's FileNotFoundError was a traceback (exit 1)
    refused(run(*args, "--out", "/proc/dlonid-x.out"), "/proc/dlonid-x.out",
            "cannot write it there", "give a path in a writable folder")


@pytest.mark.parametrize("kind,what", [("problem", "obstacles"), ("dlon", "branches")])
def test_a_problem_or_dlon_of_absurd_length_is_refused_at_once(tmp_path, kind, what):
    """100 000 obstacles or 10 000 branches: `dlonid show` ran for minutes (the DLON took
    1 GB) building a scene or a model of that size; now the list's bound, naming the file."""
    if kind == "problem":
        data = yaml.safe_load((CONFIGS / "problems" / "tiny.yaml").read_text())
        data["obstacles"] = [{"x": 0.3, "y": 0.3, "r": 0.001}] * 100_000
    else:
        data = yaml.safe_load((CONFIGS / "dlon" / "paper3.yaml").read_text())
        data["branches"] = [{**data["branches"][0], "name": f"b{i}"} for i in range(10_000)]
    path = tmp_path / f"{kind}.yaml"
    path.write_text(yaml.safe_dump(data))
    t0 = time.process_time()
    refused(run("show", f"--{kind}", path, "--out", tmp_path / "o" / "x.png"), str(path),
            f"{what}: List should have at most")
    assert time.process_time() - t0 < 20 and not (tmp_path / "o").exists()


@pytest.mark.parametrize("key", ["install.control_rate_hz", "collect.sample_rate_hz"])
def test_a_rate_that_does_not_divide_the_simulation_rate_is_a_study_error(tmp_path, key):
    # refused with the study file and the field by any command, config-hash too; run-install
    # refused it only from inside its first run, after its progress had started
    out = refused(run("config-hash", "--study", CONFIGS / "study" / "smoke.yaml", "--set",
                      f"{key}=7", "--workdir", tmp_path / "w"),
                  "smoke.yaml: invalid config", f"{key} (7) must divide sim.rate_hz (240)")
    assert f"--set {key}=" in out


# ----------------------------------------------------------------------------- item 5: --set
def test_set_on_a_scalar_parent_is_exit_2_naming_the_key(tmp_path, tiny_study):
    refused(run("collect", "--study", tiny_study, "--workdir", tmp_path / "w", "--set",
                "seed.x=1"), "seed.x", "--set seed.x")
    refused(run("collect", "--study", tiny_study, "--workdir", tmp_path / "w", "--set",
                "collect..jobs=1"), "collect..jobs")
    assert not (tmp_path / "w").exists()


def test_set_null_sets_none(tmp_path, tiny_study):
    d = yaml.safe_load(tiny_study.read_text())
    d["maps"] = {"timeout_s": 30.0}
    tiny_study.write_text(yaml.safe_dump(d))
    assert load_study(tiny_study).config.maps.timeout_s == 30.0
    assert load_study(tiny_study, sets={"maps.timeout_s": None}).config.maps.timeout_s is None
    # a None from a command's own option means "not given"
    assert load_study(tiny_study, {"maps.timeout_s": None}).config.maps.timeout_s == 30.0
    r = run("config-hash", "--study", tiny_study, "--set", "maps.timeout_s=null")
    assert r.exit_code == 0, r.output
    refused(run("config-hash", "--study", tiny_study, "--set", "seed=null"), "seed",
            "--set seed=...")


# ----------------------------------------------------------------------------- item 6
def test_circle_rect_distance_is_exact():
    half = (0.5, 0.25)
    assert circle_rect_distance(0.2, 0.1, (0, 0), 0.0, half) == 0.0
    assert circle_rect_distance(1.5, 0.0, (0, 0), 0.0, half) == pytest.approx(1.0)
    assert circle_rect_distance(0.8, 0.65, (0, 0), 0.0, half) == pytest.approx(0.5)
    # the same rectangle turned by 90 degrees about (1, 1)
    assert circle_rect_distance(1.0, 2.0, (1, 1), math.pi / 2, half) == pytest.approx(0.5)
    assert circle_rect_distance(1.3, 1.0, (1, 1), math.pi / 2, half) == pytest.approx(0.05)


@pytest.mark.parametrize("heading", [0.0, 0.4, 1.0])
def test_an_obstacle_over_a_terminal_cubes_corner_is_refused(tmp_path, heading):
    problem = yaml.safe_load((CONFIGS / "problems" / "tiny.yaml").read_text())
    problem["initial_pose"] = [0.0, 0.0, heading]
    problem["receptacles"] = [{"terminal": 0, "pose": [-0.5, 0.4, 0.0], "r": 0.02,
                               "offset": [0.0, 0.05, 0.0]}]
    dlon, _ = load_dlon("paper3")
    model = build_model(dlon, 1 / 240)
    pose = forward_kinematics(model, np.array(problem["initial_pose"]),
                              model.rest_q)[model.terminal_links[1]]
    s = model.terminal_size
    c, sn = math.cos(pose[2]), math.sin(pose[2])
    # a small obstacle just inside the corner (+s/2, +s/2) of the cube: outside the inscribed
    # circle (radius s/2), inside the square
    r = 0.004
    d = (s / 2 - 0.001) + r / math.sqrt(2)
    ox, oy = pose[0] + (c - sn) * d, pose[1] + (sn + c) * d
    assert math.hypot(ox - pose[0], oy - pose[1]) > s / 2 + r
    problem["obstacles"] = [{"x": float(ox), "y": float(oy), "r": r}]
    cfg = ProblemConfig.model_validate(problem)
    with pytest.raises(ConfigError, match="obstacles.0: overlaps the DLON's terminal_1"):
        check_problem(cfg, model, "p.yaml")
    d = (s / 2 + 0.001) * math.sqrt(2) + r  # just clear of the corner, along the diagonal
    problem["obstacles"] = [{"x": float(pose[0] + (c - sn) * d / math.sqrt(2)),
                             "y": float(pose[1] + (sn + c) * d / math.sqrt(2)), "r": r}]
    check_problem(ProblemConfig.model_validate(problem), model, "p.yaml")


def test_recreate_messages_name_the_workdir_given(tmp_path):
    w = tmp_path / "my work"
    w.mkdir()
    (w / "dataset.h5").write_bytes(b"\x89HDF\r\n\x1a\n truncated")
    study = CONFIGS / "study" / "smoke.yaml"
    refused(run("fit-sindy", "--study", study, "--workdir", w), "re-create it with",
            f"--workdir '{w}'")
    (w / "dataset.h5").unlink()
    refused(run("fit-sindy", "--study", study, "--workdir", w), f"--workdir '{w}'")


def test_an_unwritable_workdir_is_exit_2_even_as_root(tmp_path, monkeypatch):
    """The permission check itself (root passes every os.access, so it is simulated)."""
    import dlonid.paths

    monkeypatch.setattr(dlonid.paths.os, "access", lambda *a, **k: False)
    refused(run("collect", "--study", CONFIGS / "study" / "smoke.yaml", "--workdir",
                tmp_path / "w"), str(tmp_path / "w"), "not writable")
    assert not (tmp_path / "w").exists()


def test_fit_sindy_refuses_terminals_that_never_move(tmp_path, smoke_dataset):
    w = tmp_path / "w"
    w.mkdir()
    shutil.copy(smoke_dataset, w / "dataset.h5")
    with h5py.File(w / "dataset.h5", "r+") as f:
        f["y"][...] = 0.0
    before = files(w)
    refused(run("fit-sindy", "--study", CONFIGS / "study" / "smoke.yaml", "--workdir", w),
            "never move", "persistence")
    assert files(w) == before


# ----------------------------------------------------------------------------- probe failures
def test_a_huge_array_is_named_with_its_shape_and_size(tmp_path, smoke_dataset):
    path = tmp_path / "d.h5"
    shutil.copy(smoke_dataset, path)
    with h5py.File(path, "r+") as f:
        del f["y"]
        f.create_dataset("y", shape=(10**6, 10**4, 9), dtype="f8", chunks=(1, 100, 9))
    with pytest.raises(DataError) as e:
        read_dataset(path)
    assert "/y (1000000, 10000, 9)" in str(e.value) and "GiB" in str(e.value)


def test_a_deeply_nested_yaml_is_exit_2(tmp_path):
    p = tmp_path / "s.yaml"
    p.write_text("name: s\nx: " + "[" * 100000 + "]" * 100000 + "\n")
    refused(run("collect", "--study", p, "--workdir", tmp_path / "w"), str(p),
            "nested too deeply")
    assert not (tmp_path / "w").exists()


@pytest.mark.parametrize("args", [["fit-maps", "--timeout", "nan"],
                                  ["fit-maps", "--timeout", "inf"],
                                  ["eval-composite", "--gamma", "nan"]])
def test_non_finite_float_options_name_the_option(tmp_path, args):
    r = run(*args, "--study", CONFIGS / "study" / "smoke.yaml", "--workdir", tmp_path / "w")
    assert r.exit_code == 2 and "Traceback" not in r.output, r.output
    assert args[1] in r.output and "finite" in r.output, r.output
    assert not (tmp_path / "w").exists()


def test_a_collect_partial_that_is_a_file_is_exit_2(tmp_path, tiny_study):
    w = tmp_path / "w"
    w.mkdir()
    (w / ".collect-partial").write_text("x")
    refused(run("collect", "--study", tiny_study, "--workdir", w), str(w / ".collect-partial"))
    assert (w / ".collect-partial").read_text() == "x" and not (w / "dataset.h5").exists()


@pytest.mark.parametrize("stage,where", [
    ("collect", "dataset.h5"), ("collect", "collect.json"), ("fit-maps", "maps/metrics.json"),
    ("fit-maps", "maps/h.pt"), ("fit-sindy", "sindy/metrics.json"),
    ("fit-sindy", "sindy/rollout.csv"), ("eval-composite", "composite/metrics.json"),
    ("run-install", "install/metrics.json"), ("run-install", "install/tiny.rigid.h5"),
    ("report", "page/table-provenance.csv")])
def test_a_folder_at_a_final_path_is_refused_before_anything_is_written(
        tmp_path, smoke_dataset, stage, where):
    w = tmp_path / "w"
    (w / where).mkdir(parents=True)
    if stage != "collect":
        shutil.copy(smoke_dataset, w / "dataset.h5")
    before = {p: p.stat().st_mtime_ns for p in files(tmp_path)}
    extra = ["--out", w / "page" / "index.html", "--no-gifs"] if stage == "report" else []
    refused(run(stage, "--study", CONFIGS / "study" / "smoke.yaml", "--workdir", w, *extra),
            str(w / where), "is a folder")
    assert {p: p.stat().st_mtime_ns for p in files(tmp_path)} == before


def _tiny_with(change: dict) -> ProblemConfig:
    problem = yaml.safe_load((CONFIGS / "problems" / "tiny.yaml").read_text())
    for dotted, value in change.items():
        *parents, last = dotted.split(".")
        d = problem
        for k in parents:
            d = d[int(k)] if isinstance(d, list) else d[k]
        d[int(last) if isinstance(d, list) else last] = value
    return ProblemConfig.model_validate(problem)


#: tiny's receptacle 1 is at (0.4968, -0.1137), its goal 0.0465 m left and 0.0338 m above.
BAD_GEOMETRY = {
    "goal-outside": ({"receptacles.1.offset": [0.3, 0.0, 0.0]},
                     "receptacles.1.offset: terminal 1's goal .* outside the workspace"),
    "receptacle-outside": ({"receptacles.1.pose": [0.9, -0.1137, 0.0]},
                           "receptacles.1.pose: .* outside the workspace"),
    "start-outside": ({"workspace": {"x_min": 0.5, "x_max": 0.9, "y_min": -0.4, "y_max": 0.5}},
                      "initial_pose: terminal 0 starts .* outside the workspace"),
    "obstacle-on-goal": ({"obstacles": [{"x": 0.4503, "y": -0.0799, "r": 0.01}]},
                         "obstacles.0: lies over or next to terminal 1's goal"),
    "obstacle-near-goal": ({"obstacles": [{"x": 0.4503 + 0.06, "y": -0.0799, "r": 0.01}]},
                           "obstacles.0: .* r \\+ r_t \\+ r_eps = 0.062 m"),
    "receptacles-overlap": ({"receptacles.1.pose": [-0.1063, -0.2421, 3.1416]},
                            "receptacles.1: its cylinder overlaps receptacles.0"),
    "obstacle-on-receptacle": ({"obstacles": [{"x": 0.52, "y": -0.1137, "r": 0.01}]},
                               "receptacles.0: .* overlaps obstacles.0|receptacles.1: its "
                               "cylinder overlaps obstacles.0"),
    "goal-in-own-receptacle": ({"receptacles.1.offset": [-0.02, 0.0, 0.0]},
                               "receptacles.1.offset: .* inside its own receptacle"),
}


@pytest.mark.parametrize("case", sorted(BAD_GEOMETRY))
def test_an_impossible_problem_geometry_is_refused_naming_the_field(case):
    change, match = BAD_GEOMETRY[case]
    model = build_model(load_dlon("paper3")[0], 1 / 240)
    check_problem(_tiny_with({}), model, "tiny.yaml")  # tiny itself is fine
    with pytest.raises(ConfigError, match="tiny.yaml: " + match):
        check_problem(_tiny_with(change), model, "tiny.yaml")


def test_goals_whose_cubes_overlap_are_refused():
    model = build_model(load_dlon("paper3")[0], 1 / 240)
    # terminal 2's goal moved onto terminal 1's (0.4503, -0.0799), its receptacle beside it
    cfg = _tiny_with({"receptacles.2.pose": [0.4503 + 0.03, -0.0799 + 0.06, 0.0],
                      "receptacles.2.offset": [-0.03 + 0.02, -0.06 + 0.01, 0.3],
                      "r_eps": 0.0, "r_t": 0.001})
    with pytest.raises(ConfigError, match="receptacles.2: .* overlaps terminal 1's goal"):
        check_problem(cfg, model, "tiny.yaml")


def test_rects_overlap_is_exact():
    from dlonid.sim.scene import rects_overlap

    sq = ((0.0, 0.0), 0.0, (0.5, 0.5))
    assert rects_overlap(sq, ((0.99, 0.0), 0.0, (0.5, 0.5)))
    assert not rects_overlap(sq, ((1.01, 0.0), 0.0, (0.5, 0.5)))
    # turned by 45 degrees, its corner at 0.5 * sqrt(2) from its centre along x
    d = 0.5 + 0.5 * math.sqrt(2)
    assert rects_overlap(sq, ((d - 0.01, 0.0), math.pi / 4, (0.5, 0.5)))
    assert not rects_overlap(sq, ((d + 0.01, 0.0), math.pi / 4, (0.5, 0.5)))
    assert not rects_overlap(sq, ((0.9, 0.9), math.pi / 4, (0.5, 0.5)))  # corners miss


def test_run_install_refuses_a_goal_outside_the_workspace_before_running(tmp_path):
    p = tmp_path / "bad.yaml"
    data = yaml.safe_load((CONFIGS / "problems" / "tiny.yaml").read_text())
    data["dlon"] = str(CONFIGS / "dlon" / "paper3.yaml")
    data["receptacles"][1]["offset"] = [0.3, 0.0, 0.0]
    p.write_text(yaml.safe_dump(data))
    refused(run("run-install", "--study", "smoke", "--workdir", tmp_path / "w", "--problem", p),
            str(p), "receptacles.1.offset", "workspace")
    assert not (tmp_path / "w").exists()

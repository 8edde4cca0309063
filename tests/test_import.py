"""`dlonid import` / `dlonid export` (docs/log-format.md): bad logs refused with exit 2 and
nothing written, the round trip of the smoke dataset, a noisy log, static terminals."""

from __future__ import annotations

import json
import math
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from dlonid.cli import cli
from dlonid.dataset import read_dataset
from dlonid.logs import log_frame
from tests.conftest import CONFIGS

SMOKE = str(CONFIGS / "study" / "smoke.yaml")
#: Round-trip tolerances (docs/log-format.md#round-trip): the second filtering and the
#: derivative at F_c instead of the simulation rate change the arrays by at most this much.
Y_TOL, YDOT_TOL, TABLE_RTOL = 1e-4, 5e-3, 1e-2


def run(*args: str) -> tuple[int, str]:
    r = CliRunner().invoke(cli, list(args))
    return r.exit_code, r.output


def small_log(n_traj: int = 3, n: int = 200, rate: float = 30.0) -> pd.DataFrame:
    """A small valid log of 3 terminals, terminal 0 held and moving in a circle."""
    rows = []
    for k in range(n_traj):
        t = np.arange(n) / rate
        a = 0.1 * t
        rows.append(pd.DataFrame({
            "trajectory": k, "t": t, "x0": 0.1 * np.cos(a), "y0": 0.1 * np.sin(a),
            "theta0": a, "x1": 0.3 + 0.01 * t, "y1": 0.0 * t, "theta1": 0.0 * t,
            "x2": 0.0 * t - 0.2, "y2": 0.2 + 0.0 * t, "theta2": 1.0 + 0.0 * t,
            "held": 0, "static": "2" if k == 0 else ""}))
    return pd.concat(rows, ignore_index=True)


def write(df: pd.DataFrame, path: Path) -> Path:
    if path.suffix == ".csv":
        df.to_csv(path, index=False)
    else:
        df.to_parquet(path, index=False)
    return path


def mutate(kind: str, df: pd.DataFrame) -> pd.DataFrame:
    df = df.copy()
    if kind == "missing column":
        return df.drop(columns=["theta1"])
    if kind == "non-monotonic time":
        df.loc[5, "t"] = df.loc[3, "t"]
    elif kind == "units in mm":
        df[["x0", "y0", "x1", "y1", "x2", "y2"]] *= 1000
    elif kind == "units in degrees":
        df[["theta0", "theta1", "theta2"]] = np.degrees(df[["theta0", "theta1",
                                                           "theta2"]]) + 90
    elif kind == "unknown held terminal":
        df["held"] = 7
    elif kind == "text in a pose":
        df["x1"] = df["x1"].astype(object)
        df.loc[8, "x1"] = "abc"
    elif kind == "held changes":
        df.loc[10, "held"] = 1
    return df


BAD = {  # case -> words the message must contain
    "missing column": ["missing column", "theta1"],
    "non-monotonic time": ["row 6", "'t'", "not after"],
    "units in mm": ["millimetres", "x"],
    "units in degrees": ["degrees", "theta"],
    "unknown held terminal": ["held", "'7'", "not a terminal"],
    "text in a pose": ["row 9", "'x1'", "not a finite number"],
    "held changes": ["row 11", "change within"],
}


@pytest.mark.parametrize("kind", sorted(BAD))
def test_bad_log_exit_2_named_nothing_written(tmp_path, kind):
    log = write(mutate(kind, small_log()), tmp_path / "bad.csv")
    code, out = run("import", str(log), "--study", SMOKE, "--workdir", str(tmp_path / "w"))
    assert code == 2, out
    assert "Traceback" not in out
    for word in BAD[kind]:
        assert word in out, (word, out)
    assert not (tmp_path / "w").exists()


@pytest.mark.parametrize("cut, words", [
    # a file cut inside its last row: that row's last cells are missing
    (lambda text: text[:text.rindex(",", 0, len(text) - 40)], "a missing value is not one "
                                                                "terminal index"),
    # an infinite pose: shown as the cell's value, not numpy's repr
    (lambda text: text.replace("0.3,", "inf,", 1), "'x1': inf is not a finite number"),
])
def test_a_truncated_or_infinite_log_names_the_cell_plainly(tmp_path, cut, words):
    full = write(small_log(), tmp_path / "full.csv").read_text()
    log = tmp_path / "bad.csv"
    log.write_text(cut(full))
    code, out = run("import", str(log), "--study", SMOKE, "--workdir", str(tmp_path / "w"))
    assert code == 2 and words in out, out
    assert "np.float64" not in out and "Traceback" not in out
    assert not (tmp_path / "w").exists()


@pytest.mark.parametrize("content", ["", "trajectory,t,x0,y0,theta0,held\n"])
def test_empty_log_exit_2(tmp_path, content):
    (tmp_path / "e.csv").write_text(content)
    code, out = run("import", str(tmp_path / "e.csv"), "--study", SMOKE, "--workdir",
                    str(tmp_path / "w"))
    assert code == 2 and "empty" in out and not (tmp_path / "w").exists(), out


def test_wrong_suffix_and_missing_file_exit_2(tmp_path):
    for name in ("log.txt", "absent.csv"):
        code, out = run("import", str(tmp_path / name), "--study", SMOKE, "--workdir",
                        str(tmp_path / "w"))
        assert code == 2 and name in out, out
    code, out = run("export", str(tmp_path / "absent.h5"), str(tmp_path / "x.csv"))
    assert code == 2 and not (tmp_path / "x.csv").exists()


def test_bad_log_keeps_an_existing_dataset(tmp_path):
    w = tmp_path / "w"
    good = write(small_log(), tmp_path / "good.parquet")
    fmt = tmp_path / "f.yaml"
    fmt.write_text("length_s: 1.5\n")
    assert run("import", str(good), "--study", SMOKE, "--workdir", str(w), "--format",
               str(fmt))[0] == 0
    before = (w / "dataset.h5").read_bytes()
    bad = write(mutate("units in mm", small_log()), tmp_path / "bad.parquet")
    code, _ = run("import", str(bad), "--study", SMOKE, "--workdir", str(w), "--format",
                  str(fmt))
    assert code == 2 and (w / "dataset.h5").read_bytes() == before


def test_static_terminals_recorded_and_used(tmp_path):
    """A static terminal is stored per trajectory, read back, and its rows are zero in the
    evaluation's models; a terminal static in every trajectory is not scored."""
    w = tmp_path / "w"
    df = small_log(n_traj=4)
    df["static"] = "2"
    fmt = tmp_path / "f.yaml"
    fmt.write_text("length_s: 1.5\n")
    code, out = run("import", str(write(df, tmp_path / "s.csv")), "--study", SMOKE,
                    "--workdir", str(w), "--format", str(fmt))
    assert code == 0, out
    ds = read_dataset(w / "dataset.h5")
    assert ds.static is not None and ds.static[:, 2].all() and not ds.static[:, :2].any()
    assert ds.static_terminals(0) == frozenset({2}) and ds.x is None
    assert ds.attrs["imported"] and len(ds.attrs["source_sha256"]) == 64
    code, out = run("inspect", str(w / "dataset.h5"))
    assert code == 0 and "static terminals: in 16 trajectories (terminals [2])" in out, out
    assert "imported from: " in out and ds.attrs["source_sha256"] in out
    from dlonid.config import load_study
    from dlonid.evaluate.composite import evaluate_composite

    cfg = load_study(SMOKE).config.composite.model_copy(update={
        "n_e_s": 0.3, "horizon_s": 0.5, "gamma_rule": "fixed"})
    ev = evaluate_composite(ds, cfg)
    assert ev.free == [1]
    # the held terminal drives terminal 2 in the rigid body unless its rows are zero
    win = ev.windows
    assert win.row_mask()[:, 6:9].max() == 0 and win.row_mask()[:, :6].min() == 1


def test_fit_maps_refuses_imported_data(tmp_path):
    w = tmp_path / "w"
    fmt = tmp_path / "f.yaml"
    fmt.write_text("length_s: 1.5\n")
    assert run("import", str(write(small_log(), tmp_path / "g.csv")), "--study", SMOKE,
               "--workdir", str(w), "--format", str(fmt))[0] == 0
    code, out = run("fit-maps", "--study", SMOKE, "--workdir", str(w))
    assert code == 2 and "dlonid import" in out and "no state" in out, out


def test_round_trip_smoke_dataset(tmp_path, smoke_dataset):
    """export -> import gives the arrays back within the stated tolerances, and Table II
    within TABLE_RTOL (docs/log-format.md#round-trip)."""
    for suffix in (".csv", ".parquet"):
        log = tmp_path / f"smoke{suffix}"
        assert run("export", str(smoke_dataset), str(log))[0] == 0
        w = tmp_path / f"w{suffix}"
        code, out = run("import", str(log), "--study", SMOKE, "--workdir", str(w))
        assert code == 0, out
        a, b = read_dataset(smoke_dataset), read_dataset(w / "dataset.h5")
        assert b.y.shape == a.y.shape and np.array_equal(a.split, b.split)
        assert np.array_equal(a.t, b.t) and np.array_equal(a.u, b.u)
        assert np.abs(a.y - b.y).max() < Y_TOL
        assert np.abs(a.ydot - b.ydot).max() < YDOT_TOL
    orig = tmp_path / "orig"
    orig.mkdir()
    (orig / "dataset.h5").write_bytes(smoke_dataset.read_bytes())
    tables = []
    for wd in (orig, tmp_path / "w.csv"):
        code, out = run("-q", "eval-composite", "--study", SMOKE, "--workdir", str(wd))
        assert code == 0, out
        tables.append(json.loads((wd / "composite" / "metrics.json").read_text()))
    for model in ("rigid", "least_squares", "composite", "composite_residual", "persistence"):
        for key in ("trans_mean_m", "rot_mean_rad"):
            assert tables[1][model][key] == pytest.approx(tables[0][model][key],
                                                          rel=TABLE_RTOL), (model, key)
    assert tables[1]["gamma"] == tables[0]["gamma"]


def noisy(df: pd.DataFrame, rate: float, seed: int = 0) -> pd.DataFrame:
    """Noise (2 mm, 5 mrad), ±20 % timestamp jitter, 1 % dropped frames, a NaN burst."""
    rng = np.random.default_rng(seed)
    df = df.copy()
    df["t"] = df["t"] + rng.uniform(-0.2, 0.2, len(df)) / rate
    for c in df.columns:
        if c[:1] in "xy" and c[1:].isdigit() or c.startswith("theta"):
            df[c] = df[c] + rng.normal(0, 5e-3 if c.startswith("theta") else 2e-3, len(df))
    df.loc[300:304, "x1"] = np.nan  # 5 frames: longer than max_gap_s at 30 Hz, a split
    df.loc[700:701, "y2"] = np.nan  # 2 frames: bridged
    return df[rng.random(len(df)) >= 0.01]


def test_noisy_log_imports_with_counts_and_table_ii(tmp_path, smoke_dataset):
    ds = read_dataset(smoke_dataset)
    log = write(noisy(log_frame(ds), ds.sample_rate_hz), tmp_path / "noisy.csv")
    fmt = tmp_path / "f.yaml"
    fmt.write_text("length_s: 3.6\n")  # jitter shortens the 3.97 s trajectories
    w = tmp_path / "w"
    code, out = run("import", str(log), "--study", SMOKE, "--workdir", str(w), "--format",
                    str(fmt))
    assert code == 0, out
    counts = json.loads((w / "import.json").read_text())["counts"]
    assert counts["nan_rows"] >= 5 and counts["gaps_split"] >= 1
    assert counts["gaps_bridged"] >= 5  # the dropped frames and the short burst
    assert f"{counts['gaps_bridged']} gaps bridged" in out
    assert json.loads(read_dataset(w / "dataset.h5").attrs["import_counts"]) == counts
    code, out = run("-q", "eval-composite", "--study", SMOKE, "--workdir", str(w))
    assert code == 0, out
    m = json.loads((w / "composite" / "metrics.json").read_text())
    assert all(math.isfinite(m[k]["trans_mean_m"]) for k in ("rigid", "composite",
                                                             "persistence"))


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                 HealthCheck.function_scoped_fixture])
@given(st.lists(st.sampled_from(["", "nan", "1e400", "-", "x", "0", "1;2", "3", "-1", "2.5",
                                 "inf", " ", "1e-9"]), min_size=1, max_size=6),
       st.sampled_from(["t", "x0", "theta1", "held", "static", "trajectory", "vx"]))
def test_hostile_cells_never_traceback(tmp_path, cells, column):
    """Any cell text in any column: exit 0 or 2 with a message, never a traceback."""
    df = small_log()
    df["vx"], df["vy"], df["wz"] = 0.0, 0.0, 0.0
    df = df.astype(object)
    for i, text in enumerate(cells):
        df.loc[3 * i + 1, column] = text
    here = Path(tempfile.mkdtemp(dir=tmp_path))  # one folder per example
    log = here / "h.csv"
    df.to_csv(log, index=False)
    code, out = run("import", str(log), "--study", SMOKE, "--workdir", str(here / "w"),
                    "--format", str(_fmt(here)))
    assert code in (0, 2) and "Traceback" not in out, out
    assert (code == 0) == (here / "w" / "dataset.h5").exists()


def _fmt(folder: Path) -> Path:
    p = folder / "f.yaml"
    p.write_text("length_s: 1.5\n")
    return p


def test_report_says_imported_and_from_where():
    from dlonid.report.build import imported_line

    assert imported_line({"seed": 1}) is None  # a simulated dataset
    line = imported_line({"imported": True, "source": "/data/mocap.csv", "source_sha256": "ab" * 32,
                          "import_counts": json.dumps({"rows": 10, "nan_rows": 2,
                                                       "gaps_bridged": 1, "gaps_split": 0}),
                          "u_source": "commanded"})
    assert line is not None and "/data/mocap.csv" in line and "ab" * 32 in line
    assert "2 with missing poses" in line


def test_faster_log_resampled_and_u_derived(tmp_path):
    """A 100 Hz log without commanded u: resampled to F_c = 30 Hz (m = 3), poses on the grid
    as the log's functions, u the held terminal's measured velocity."""
    df = small_log(n_traj=3, n=600, rate=100.0)
    w = tmp_path / "w"
    code, out = run("import", str(write(df, tmp_path / "f.parquet")), "--study", SMOKE,
                    "--workdir", str(w), "--format", str(_fmt(tmp_path)))
    assert code == 0, out
    ds = read_dataset(w / "dataset.h5")
    assert ds.sample_rate_hz == 30 and ds.n_steps == 45 and ds.attrs["import_oversampling"] == 3
    assert ds.n_trajectories == 3 * 4  # 6 s each: four 1.5 s pieces
    t0 = np.array(json.loads(ds.attrs["source_t0_s"]))[:, None] + ds.t[None, :]
    # x1 = 0.3 + 0.01 t, theta0 = 0.1 t; a grid one log step (0.01 s) off would miss by 1e-4
    # and 1e-3; the filter's end transients on a ramp stay below 5e-5
    assert np.abs(ds.y[..., 3] - (0.3 + 0.01 * t0)).max() < 5e-5
    assert np.abs(ds.y[..., 2] - 0.1 * t0).max() < 5e-4
    assert ds.attrs["u_source"].startswith("derived")
    assert np.array_equal(ds.u, ds.ydot[..., 0:3])
    # the held terminal turns at 0.1 rad/s; away from a segment's ends (the filter's end
    # transients: the first and last piece of each log trajectory) the derivative is exact
    inner = [i for i, s in enumerate(json.loads(ds.attrs["source_t0_s"])) if 1 < s < 4]
    assert len(inner) == 6 and np.abs(ds.u[inner, :, 2] - 0.1).max() < 1e-4
    (tmp_path / "e.yaml").write_text("length_s: 1.5\nedge_s: 0.5\n")  # 6 s - 2 x 0.5 s
    code, out = run("import", str(tmp_path / "f.parquet"), "--study", SMOKE, "--workdir",
                    str(tmp_path / "w2"), "--format", str(tmp_path / "e.yaml"))
    assert code == 0, out
    ds2 = read_dataset(tmp_path / "w2" / "dataset.h5")
    assert ds2.n_trajectories == 3 * 3
    assert json.loads(ds2.attrs["source_t0_s"])[0] == pytest.approx(0.5, abs=1e-9)


def test_simulated_dataset_not_replaced_without_force(tmp_path, smoke_dataset):
    w = tmp_path / "w"
    w.mkdir()
    (w / "dataset.h5").write_bytes(smoke_dataset.read_bytes())
    log = write(small_log(), tmp_path / "g.csv")
    args = ["import", str(log), "--study", SMOKE, "--workdir", str(w), "--format",
            str(_fmt(tmp_path))]
    code, out = run(*args)
    assert code == 2 and "--force" in out and not (w / "import.json").exists(), out
    assert (w / "dataset.h5").read_bytes() == smoke_dataset.read_bytes()
    assert run(*args, "--force")[0] == 0 and read_dataset(w / "dataset.h5").attrs["imported"]
    assert run(*args)[0] == 0  # an import replaces an import


def test_terminal_static_in_some_trajectories_only(tmp_path):
    """Terminal 2 static in the first log trajectory only: it is scored in every window, and
    in that trajectory's windows the rigid body predicts it at rest (its rows are zero)."""
    from dlonid.config import load_study
    from dlonid.evaluate.composite import evaluate_composite, make_windows

    w = tmp_path / "w"
    df = small_log(n_traj=6)  # static "2" in trajectory 0 only
    assert run("import", str(write(df, tmp_path / "m.csv")), "--study", SMOKE, "--workdir",
               str(w), "--format", str(_fmt(tmp_path)))[0] == 0
    ds = read_dataset(w / "dataset.h5")
    assert ds.static is not None and 0 < ds.static[:, 2].sum() < ds.n_trajectories
    cfg = load_study(SMOKE).config.composite.model_copy(update={
        "n_e_s": 0.3, "horizon_s": 0.5, "gamma_rule": "fixed"})
    assert evaluate_composite(ds, cfg).free == [1, 2]
    win = make_windows(ds, "train", 9, 15)
    mask = win.row_mask()[:, 6:9, 0]
    assert np.array_equal(mask.min(axis=1) == 0, ds.static[win.traj, 2])

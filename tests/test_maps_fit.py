"""fit-maps as a library: reproducible, resumable, general in terminals and held terminal."""

from pathlib import Path

import numpy as np
import optuna
import pytest

from dlonid.config import MapsConfig, load_study
from dlonid.dataset import Dataset, output_names, read_dataset
from dlonid.errors import DataError
from dlonid.maps.fit import fit_maps, prepare, study_key, write_maps
from dlonid.maps.mlp import load_map
from dlonid.maps.tune import storage
from dlonid.se2 import compose

TIMING = ("wall_time_s", "trial_seconds_median", "tuning_seconds")


def tiny_cfg(**kw) -> MapsConfig:
    base = load_study("smoke").config.maps.model_dump()
    base.update({"n_trials": 2, "max_epochs": 6, **kw})
    return MapsConfig.model_validate(base)


def strip_timing(m):
    if isinstance(m, dict):
        return {k: strip_timing(v) for k, v in m.items() if k not in TIMING}
    return m


@pytest.fixture(scope="module")
def smoke(smoke_dataset):
    return read_dataset(smoke_dataset)


def finished_params(maps_dir: Path, role: str):
    st = storage(f"sqlite:///{(maps_dir / 'optuna.db').resolve()}")
    (summary,) = [s for s in optuna.get_all_study_summaries(st) if s.study_name[0] == role]
    trials = optuna.load_study(study_name=summary.study_name, storage=st).get_trials()
    return [(t.params, t.state.name, t.value) for t in trials if t.state.name != "FAIL"]


def test_seeded_run_is_reproducible(smoke, tmp_path):
    cfg = tiny_cfg()
    a = fit_maps(smoke, cfg, seed=5, maps_dir=tmp_path / "a")
    b = fit_maps(smoke, cfg, seed=5, maps_dir=tmp_path / "b")
    assert strip_timing(a.metrics) == strip_timing(b.metrics)
    for key in ("h", "H", "hH"):  # docs/formats.md#maps keys, nested form
        assert {"trans_err_m", "rot_err_rad"} & set(a.metrics[key])
    assert a.metrics["n_trials"] == 4 and a.metrics["h"]["n_trials"] == 2
    c = fit_maps(smoke, cfg, seed=6, maps_dir=tmp_path / "c")
    assert c.metrics["h"]["hyperparameters"] != a.metrics["h"]["hyperparameters"]


def test_interrupted_study_resumes_as_if_uninterrupted(smoke, tmp_path):
    once = fit_maps(smoke, tiny_cfg(n_trials=3), seed=2, maps_dir=tmp_path / "once")
    split = tmp_path / "split"
    fit_maps(smoke, tiny_cfg(n_trials=2), seed=2, maps_dir=split)
    # a run killed mid-trial leaves a RUNNING trial behind
    st = storage(f"sqlite:///{(split / 'optuna.db').resolve()}")
    key = study_key(tiny_cfg(), 2, prepare(smoke).sha256())
    optuna.load_study(study_name=f"h-{key}", storage=st).ask()
    resumed = fit_maps(smoke, tiny_cfg(n_trials=3), seed=2, maps_dir=split)
    for role in ("h", "H"):
        assert finished_params(split, role) == finished_params(tmp_path / "once", role)
    assert resumed.metrics["h"]["n_failed"] == 1 and resumed.metrics["h"]["n_trials"] == 3
    m1, m2 = strip_timing(once.metrics), strip_timing(resumed.metrics)
    for m in (m1, m2):  # the failed trial took a trial number
        m["h"].pop("n_failed"), m["h"].pop("best_trial")
    assert m1 == m2
    # a finished study runs no new trial when re-run: same answer
    again = fit_maps(smoke, tiny_cfg(n_trials=3), seed=2, maps_dir=split)
    assert strip_timing(again.metrics) == strip_timing(resumed.metrics)


def test_written_artifacts(smoke, tmp_path):
    res = fit_maps(smoke, tiny_cfg(), seed=1, maps_dir=tmp_path)
    write_maps(res, tmp_path, {"seed": 1})
    h, H = load_map(tmp_path / "h.pt"), load_map(tmp_path / "H.pt")
    data = prepare(smoke)
    q_te, y_te = data.rows(2)
    assert np.array_equal(h.predict(q_te), res.h.predict(q_te))
    assert h.input_names == data.joint_names and H.input_names == data.y_rel_names
    rows = np.genfromtxt(tmp_path / "trajectory.csv", delimiter=",", names=True)
    i, t = res.metrics["trajectory"]["dataset_index"], res.metrics["trajectory"]["terminal"]
    assert smoke.split[i] == 2 and t != smoke.held_terminal
    np.testing.assert_allclose(rows["x"], smoke.y[i, :, 3 * t], atol=1e-8)
    np.testing.assert_allclose(rows["theta"], smoke.y[i, :, 3 * t + 2], atol=1e-8)
    # reconstruction in the world frame: close to the record (cm level even on this budget)
    assert np.abs(rows["x_hH"] - rows["x"]).max() < 0.05
    assert np.abs(rows["theta_hH"] - rows["theta"]).max() < 0.3
    assert len(list((tmp_path / "trials").glob("*/*.pt"))) == 2  # only the best per network


def chain_dataset(n_t=4, held=2, n_traj=12, n_steps=40, links=3, seed=0) -> Dataset:
    """A synthetic DLON: a star of n_t planar chains, terminals at the chain ends, joint angles
    moving smoothly, the held terminal's pose moving too. y_rel is an exact function of q."""
    rng = np.random.default_rng(seed)
    t = np.arange(n_steps) / 30.0
    # Like a stiff DLON, the shape has few degrees of freedom: q = A s with a 3-d latent s,
    # so the terminals' relative poses determine q and H exists.
    amp = rng.uniform(0.5, 1.0, (n_traj, 1, 3))
    phase = rng.uniform(0, 2 * np.pi, (n_traj, 1, 3))
    s = amp * np.sin(2.0 * t[None, :, None] + phase)
    q = s @ (0.15 * rng.standard_normal((3, n_t * links)))  # (n_traj, n_steps, n_joints)
    heading = 2 * np.pi * np.arange(n_t) / n_t
    ends = []
    for b in range(n_t):
        pose = np.zeros((n_traj, n_steps, 3))
        pose[..., 2] = heading[b]
        for j in range(links):
            pose = compose(pose, np.stack([np.full(q.shape[:2], 0.1), np.zeros(q.shape[:2]),
                                           q[..., b * links + j]], axis=-1))
        ends.append(pose)
    ends = np.stack(ends, axis=2)  # junction frame, (n_traj, n_steps, n_t, 3)
    junction = np.stack([0.2 * np.sin(t), 0.1 * t, 0.3 * t], axis=-1)[None].repeat(n_traj, 0)
    world = compose(junction[:, :, None, :], ends)
    y = world.reshape(n_traj, n_steps, 3 * n_t)
    x = np.concatenate([world[:, :, held, :], q], axis=-1)
    split = np.array([0] * (n_traj - 4) + [1, 1, 2, 2], dtype=np.int8)
    return Dataset(y=y, ydot=np.zeros_like(y), u=np.zeros((n_traj, n_steps, 3)), t=t,
                   split=split, n_terminals=n_t, held_terminal=held, sample_rate_hz=30.0,
                   output_names=output_names(n_t), x=x,
                   state_names=(f"x{held}", f"y{held}", f"theta{held}")
                   + tuple(f"q{i}" for i in range(n_t * links)))


def test_any_number_of_terminals_and_held_terminal(tmp_path):
    ds = chain_dataset()
    search = {**tiny_cfg().search.model_dump(), "batch_sizes": [32], "lr": [5e-3, 1e-2]}
    res = fit_maps(ds, tiny_cfg(n_trials=2, max_epochs=30, patience=30, search=search), seed=0,
                   maps_dir=tmp_path)
    m = res.metrics
    assert m["free_terminals"] == [0, 1, 3] and m["held_terminal"] == 2
    assert len(m["y_rel_names"]) == 12 and "x2_rel" not in m["y_rel_names"]
    assert len(m["h"]["trans_err_per_terminal_m"]) == 3
    # the networks learn: clearly better than predicting the training mean
    assert m["h"]["trans_err_m"] < 0.5 * m["baselines"]["mean"]["h"]["trans_err_m"]
    assert m["H"]["rot_err_rad"] < 0.7 * m["baselines"]["mean"]["H"]["rot_err_rad"]
    assert m["trajectory"]["terminal"] == 0


def test_dataset_without_state_refused(smoke):
    from dataclasses import replace

    with pytest.raises(DataError, match=r"no /x.*dlonid collect"):
        prepare(replace(smoke, x=None, state_names=None), "some.h5")


@pytest.mark.slow
def test_two_jobs_same_result_as_one(smoke, tmp_path):
    cfg = tiny_cfg()
    one = fit_maps(smoke, cfg, seed=3, maps_dir=tmp_path / "one", jobs=1)
    two = fit_maps(smoke, cfg, seed=3, maps_dir=tmp_path / "two", jobs=2)
    m1, m2 = strip_timing(one.metrics), strip_timing(two.metrics)
    m1["budget"].pop("jobs"), m2["budget"].pop("jobs")
    assert m1 == m2


def test_lbfgs_study_searches_the_network_only_and_is_reproducible(smoke, tmp_path):
    """solver: lbfgs tunes layers, width and activation (no lr, weight decay or batch to
    search), trains on every train_stride-th sample, and is seeded like the AdamW study."""
    cfg = tiny_cfg(solver="lbfgs", train_stride=3, lbfgs_iters=5, max_epochs=4)
    a = fit_maps(smoke, cfg, seed=5, maps_dir=tmp_path / "a")
    b = fit_maps(smoke, cfg, seed=5, maps_dir=tmp_path / "b")
    assert strip_timing(a.metrics) == strip_timing(b.metrics)
    for role in ("h", "H"):
        assert set(a.metrics[role]["hyperparameters"]) == {"n_layers", "width", "activation"}
    adamw = fit_maps(smoke, tiny_cfg(max_epochs=4), seed=5, maps_dir=tmp_path / "c")
    assert a.metrics["h"]["study"] != adamw.metrics["h"]["study"]
    assert a.metrics["h"]["trans_err_m"] < a.metrics["baselines"]["mean"]["h"]["trans_err_m"]


def test_train_stride_takes_every_kth_sample_of_each_trajectory(smoke):
    data = prepare(smoke)
    q, y = data.rows(0, 4)
    train = data.split == 0
    assert np.array_equal(q, data.q[train][:, ::4].reshape(-1, data.q.shape[-1]))
    assert np.array_equal(y[:3], data.y_rel[train][0, [0, 4, 8]])
    assert len(q) == train.sum() * len(range(0, data.q.shape[1], 4))


def test_study_key_leaves_out_later_settings_at_their_defaults():
    """A config that does not use solver / lbfgs_* / train_stride keeps the study name it had
    before they existed (its stored trials are resumed); setting any of them renames it."""
    import hashlib
    import json

    from dlonid.maps.fit import _STUDY_KEYS, TRAINING_VERSION

    cfg = tiny_cfg()
    old = {"data": "d", "seed": 3, "training_version": TRAINING_VERSION,
           **cfg.model_dump(mode="json", include=set(_STUDY_KEYS))}
    expected = hashlib.sha256(json.dumps(old, sort_keys=True).encode()).hexdigest()[:12]
    assert study_key(cfg, 3, "d") == expected
    for change in ({"solver": "lbfgs"}, {"train_stride": 2}, {"lbfgs_iters": 7}):
        assert study_key(tiny_cfg(**change), 3, "d") != expected

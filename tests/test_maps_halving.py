"""The fit-maps speed levers of issue #15: the successive-halving pruner and the cosine
schedule; a halving study is reproducible and resumes as if uninterrupted."""

import math

import numpy as np
import optuna
import pytest
from optuna.trial import TrialState

from dlonid.dataset import read_dataset
from dlonid.maps.fit import fit_maps, prepare, study_key
from dlonid.maps.mlp import MLPRegressor, cosine_lr, torch_runtime
from dlonid.maps.tune import HalvingPruner, storage

from .test_maps_fit import finished_params, strip_timing, tiny_cfg


@pytest.fixture(scope="module")
def smoke(smoke_dataset):
    return read_dataset(smoke_dataset)


def halving_cfg(**kw):
    return tiny_cfg(solver="lbfgs", train_stride=3, lbfgs_iters=3, max_epochs=6,
                    pruner="halving", pruner_warmup_epochs=2, pruner_reduction=2,
                    pruner_startup_trials=1, **kw)


def run(study, curve, pruner):
    """Report ``curve`` epoch by epoch as a trial would; True if the pruner stopped it."""
    trial = study.ask()
    for step, value in enumerate(curve):
        trial.report(value, step)
        if pruner.prune(study, study._storage.get_trial(trial._trial_id)):
            study.tell(trial, state=TrialState.PRUNED)
            return True
    study.tell(trial, min(curve))
    return False


def test_halving_pruner_rungs_and_promotion_rule():
    p = HalvingPruner(min_epochs=2, eta=3, n_startup_trials=1)
    # rungs end after 2, 6, 18 epochs: steps 1, 5, 17
    assert [s for s in range(20) if p.rung_step(s) is not None] == [1, 5, 17]
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study()
    assert not run(study, [1.0, 0.5, 0.4, 0.3, 0.2, 0.1, 0.05], p)  # startup: never pruned
    assert run(study, [1.0, 0.6, 0.1], p)        # worse than the best at rung 0: stops there
    assert not run(study, [1.0, 0.4, 0.35, 0.3, 0.25, 0.08], p)  # better at rungs 0, 1
    # four finished trials at rung 0 (0.5, 0.6, 0.4 and this one): the best 4 // 3 = 1 go on
    assert run(study, [1.0, 0.45, 0.1], p)
    # a FAIL trial (an interrupt) does not compete: its excellent rung value is ignored
    failed = study.ask()
    failed.report(1e-9, 1)
    study.tell(failed, state=TrialState.FAIL)
    assert not run(study, [1.0, 0.39, 0.3, 0.2, 0.1, 0.07], p)


def test_cosine_schedule_warms_up_then_decays_to_zero():
    at = cosine_lr(0.01, steps_per_epoch=10, epochs=5)
    lrs = np.array([at(t) for t in range(50)])
    assert lrs[0] == pytest.approx(0.001) and lrs[9] == pytest.approx(0.01)
    assert np.all(np.diff(lrs[9:]) <= 0) and lrs[-1] < 1e-4
    assert math.isclose(at(10 + 20), 0.005, rel_tol=1e-12)  # half way through the decay


def test_cosine_fit_is_seeded_and_learns():
    rng = np.random.default_rng(0)
    x = rng.standard_normal((400, 3))
    y = np.c_[np.sin(x[:, 0]) + x[:, 1], x[:, 2] * x[:, 0]]
    xv = rng.standard_normal((100, 3))
    yv = np.c_[np.sin(xv[:, 0]) + xv[:, 1], xv[:, 2] * xv[:, 0]]

    def fit(seed):
        with torch_runtime(1):
            return MLPRegressor(hidden=(32, 32), activation="silu", lr=1e-2,
                                schedule="cosine", batch_size=50, max_epochs=30,
                                patience=30, seed=seed).fit(x, y, xv, yv)

    a, b, c = fit(1), fit(1), fit(2)
    assert a.history_ == b.history_ and a.history_ != c.history_
    assert a.best_val_loss_ < 0.05 * a.history_[0]
    with pytest.raises(ValueError, match="schedule"):
        MLPRegressor(schedule="step").fit(x, y, xv, yv)


def test_halving_study_is_reproducible_and_resumes(smoke, tmp_path):
    cfg = halving_cfg(n_trials=4)
    once = fit_maps(smoke, cfg, seed=2, maps_dir=tmp_path / "once")
    again = fit_maps(smoke, cfg, seed=2, maps_dir=tmp_path / "again")
    assert strip_timing(once.metrics) == strip_timing(again.metrics)
    assert once.metrics["h"]["n_pruned"] + once.metrics["H"]["n_pruned"] >= 1  # it prunes
    plain = cfg.model_copy(update={"pruner": "median"})
    assert study_key(cfg, 2, "d") != study_key(plain, 2, "d")  # the pruner names the study
    split = tmp_path / "split"
    fit_maps(smoke, halving_cfg(n_trials=2), seed=2, maps_dir=split)
    # a run killed mid-trial leaves a RUNNING trial behind, with a rung value reported that
    # would beat every other trial if it competed
    st = storage(f"sqlite:///{(split / 'optuna.db').resolve()}")
    key = study_key(cfg, 2, prepare(smoke).sha256())
    orphan = optuna.load_study(study_name=f"h-{key}", storage=st).ask()
    orphan.report(1e-12, 1)
    resumed = fit_maps(smoke, cfg, seed=2, maps_dir=split)
    for role in ("h", "H"):
        assert finished_params(split, role) == finished_params(tmp_path / "once", role)
    m1, m2 = strip_timing(once.metrics), strip_timing(resumed.metrics)
    assert m2["h"]["n_failed"] == 1
    for m in (m1, m2):  # the failed trial took a trial number
        m["h"].pop("n_failed"), m["h"].pop("best_trial")
    assert m1 == m2

"""The map MLP: it learns, it is seeded, and save -> load gives identical predictions."""

import numpy as np
import pytest
import torch

from dlonid.errors import DataError, MissingArtifactError
from dlonid.maps.mlp import ACTIVATIONS, MLPRegressor, load_map, save_map, torch_runtime


def toy(n, seed):
    """A smooth map R^3 -> R^2 with inputs and outputs far from unit scale (standardisation
    must handle it): inputs ~ 5 + 1e-3 N(0, 1), outputs ~ 1e-2."""
    rng = np.random.default_rng(seed)
    x = 5.0 + 1e-3 * rng.standard_normal((n, 3))
    z = (x - 5.0) / 1e-3
    y = 1e-2 * np.c_[np.sin(z[:, 0]) + 0.5 * z[:, 1], z[:, 2] * z[:, 0] / 3]
    return x, y


@pytest.fixture(scope="module")
def fitted():
    x, y = toy(800, 0)
    xv, yv = toy(200, 1)
    with torch_runtime(1):
        reg = MLPRegressor(hidden=(32, 32), activation="tanh", lr=5e-3, batch_size=64,
                           max_epochs=60, patience=60, seed=7).fit(
            x, y, xv, yv, input_names=("a", "b", "c"), output_names=("u", "v"))
    return reg, (x, y, xv, yv)


def test_learns_a_smooth_map(fitted):
    reg, (_, _, xv, yv) = fitted
    err = reg.predict(xv) - yv
    # standardised validation MSE well below the variance (1.0) a constant would leave
    assert reg.best_val_loss_ < 0.02
    assert np.sqrt((err ** 2).mean()) < 0.15 * yv.std()
    assert reg.history_[reg.best_epoch_] == reg.best_val_loss_ == min(reg.history_)
    assert reg.module_.n_params == 3 * 32 + 32 + 32 * 32 + 32 + 32 * 2 + 2


def test_same_seed_same_network_other_seed_another(fitted):
    reg, (x, y, xv, yv) = fitted
    with torch_runtime(1):
        again = MLPRegressor(**reg.get_params()).fit(x, y, xv, yv)
        other = MLPRegressor(**{**reg.get_params(), "seed": 8, "max_epochs": 3}).fit(x, y, xv,
                                                                                   yv)
    assert again.history_ == reg.history_
    assert np.array_equal(again.predict(xv), reg.predict(xv))
    assert other.history_[0] != reg.history_[0]


def test_save_load_identical_predictions(fitted, tmp_path):
    reg, (_, _, xv, _) = fitted
    path = tmp_path / "net.pt"
    save_map(path, reg.module_, meta={"role": "h", "note": [1, 2]})
    net = load_map(path)
    assert np.array_equal(net.predict(xv), reg.predict(xv))
    assert net.input_names == ("a", "b", "c") and net.output_names == ("u", "v")
    assert net.architecture == reg.module_.architecture and net.meta["role"] == "h"
    assert not list(tmp_path.glob(".*tmp*"))  # atomic write left nothing behind


def test_saved_file_is_usable_without_dlonid(fitted, tmp_path):
    # The file alone (plain torch, weights_only) rebuilds the network: the documented format.
    reg, (_, _, xv, _) = fitted
    path = tmp_path / "net.pt"
    save_map(path, reg.module_)
    obj = torch.load(path, weights_only=True)
    a, z = obj["architecture"], obj["normalisation"]
    layers, width = [], a["n_in"]
    for w in a["hidden"]:
        layers += [torch.nn.Linear(width, w), {"tanh": torch.nn.Tanh}[a["activation"]]()]
        width = w
    layers.append(torch.nn.Linear(width, a["n_out"]))
    seq = torch.nn.Sequential(*layers)
    seq.load_state_dict(obj["state_dict"])
    with torch.no_grad():
        xt = torch.as_tensor(xv)
        y = z["y_mean"] + z["y_std"] * seq(((xt - z["x_mean"]) / z["x_std"]).float()).double()
    np.testing.assert_allclose(y.numpy(), reg.predict(xv), rtol=0, atol=1e-12)


def test_constant_input_column_is_harmless():
    x, y = toy(200, 2)
    x[:, 1] = 3.0
    with torch_runtime(1):
        reg = MLPRegressor(hidden=(8,), max_epochs=3, seed=0).fit(x, y, x, y)
    assert np.isfinite(reg.best_val_loss_) and np.all(np.isfinite(reg.predict(x)))


def test_load_errors(tmp_path):
    with pytest.raises(MissingArtifactError, match="dlonid fit-maps"):
        load_map(tmp_path / "none.pt")
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a torch file")
    with pytest.raises(DataError, match="not a readable network"):
        load_map(bad)
    other = tmp_path / "other.pt"
    torch.save({"format": "dlonid.maps.mlp", "format_version": 99}, other)
    with pytest.raises(DataError, match="version 99"):
        load_map(other)


def test_torch_runtime_restores_settings():
    before = (torch.get_num_threads(), torch.are_deterministic_algorithms_enabled())
    with torch_runtime(1):
        assert torch.get_num_threads() == 1 and torch.are_deterministic_algorithms_enabled()
    assert (torch.get_num_threads(), torch.are_deterministic_algorithms_enabled()) == before


def test_unknown_activation_refused():
    assert set(ACTIVATIONS) == {"tanh", "silu", "relu"}
    with pytest.raises(ValueError, match="activation"):
        MLPRegressor(activation="sigmoid").fit(np.zeros((4, 1)), np.zeros((4, 1)),
                                               np.zeros((4, 1)), np.zeros((4, 1)))


def test_lbfgs_learns_the_map_better_than_adamw_on_the_same_network(fitted):
    """Full-batch L-BFGS (the paper study's solver): on the same network and seed it fits the
    smooth toy map with a far lower validation loss than the AdamW fixture, reproducibly."""
    reg, (x, y, xv, yv) = fitted
    kw = {"hidden": (32, 32), "activation": "tanh", "solver": "lbfgs", "max_epochs": 15,
          "patience": 15, "lbfgs_iters": 20, "seed": 7}
    with torch_runtime(1):
        a = MLPRegressor(**kw).fit(x, y, xv, yv)
        b = MLPRegressor(**kw).fit(x, y, xv, yv)
    assert a.history_ == b.history_ and np.array_equal(a.predict(xv), b.predict(xv))
    assert a.best_val_loss_ < 0.2 * reg.best_val_loss_
    assert a.history_[a.best_epoch_] == a.best_val_loss_ == min(a.history_)
    assert len(a.history_) <= 15


def test_lbfgs_l2_penalty_shrinks_the_weights(fitted):
    _, (x, y, xv, yv) = fitted
    kw = {"hidden": (16,), "solver": "lbfgs", "max_epochs": 5, "seed": 0}
    with torch_runtime(1):
        free = MLPRegressor(**kw).fit(x, y, xv, yv).module_
        held = MLPRegressor(**kw, weight_decay=1e-2).fit(x, y, xv, yv).module_
    norm = [sum(float((p.detach() ** 2).sum()) for p in n.net.parameters()) for n in (free, held)]
    assert norm[1] < norm[0]


def test_unknown_solver_refused():
    with pytest.raises(ValueError, match="solver 'sgd'"):
        MLPRegressor(solver="sgd").fit(np.zeros((4, 1)), np.zeros((4, 1)), np.zeros((4, 1)),
                                       np.zeros((4, 1)))


def test_lbfgs_longer_memory_reaches_a_lower_loss_in_the_same_iterations(fitted):
    """The paper study's ``lbfgs_history: 100`` (was 20): with more curvature pairs the same
    iteration budget ends lower (on the paper study's Ĥ: validation loss 1.0e-6 -> 5.4e-7,
    docs/notes/2026-12-24-speed2.md). Here on the toy map: at least 10 % lower, and the memory
    reaches torch's optimizer (a history of 1 is far worse)."""
    _, (x, y, xv, yv) = fitted
    kw = {"hidden": (32, 32), "activation": "tanh", "solver": "lbfgs", "max_epochs": 10,
          "patience": 10, "lbfgs_iters": 20, "seed": 7}
    with torch_runtime(1):
        loss = {m: MLPRegressor(**kw, lbfgs_history=m).fit(x, y, xv, yv).best_val_loss_
                for m in (1, 20, 100)}
    assert loss[100] < 0.9 * loss[20] < 0.9 * loss[1], loss

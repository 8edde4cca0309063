"""The model registry: every registered model passes the interface checker and drives the
TM-MPC; unknown names are refused everywhere with the registered ones listed; the MPC
backends are a registry too."""

from __future__ import annotations

import numpy as np
import pytest
from click.testing import CliRunner

from dlonid.cli import cli
from dlonid.config import InstallConfig, MpcConfig, StudyConfig
from dlonid.control.backends import backends, get_backend
from dlonid.control.install import make_model
from dlonid.control.mpc import TmMpc
from dlonid.errors import ConfigError
from dlonid.models import CompositeModel, LeastSquaresModel, RigidBodyModel, registry
from dlonid.models.check import ModelCheckError, check_model
from dlonid.models.registry import ModelContext, UnknownModelError

from .test_control import Y0, _geom

SPECS = registry.specs()


def _context(spec: registry.ModelSpec, n_terminals: int = 3, held: int = 0,
             seed: int = 0) -> ModelContext:
    art = (spec.example(n_terminals, held, np.random.default_rng(seed))
           if spec.example is not None else None)
    return ModelContext(n_terminals, held, InstallConfig(), N_e=10, artifact=art)


def test_the_shipped_models_are_registered_in_table_order():
    names = registry.names()
    assert names[:5] == ("rigid", "least_squares", "composite", "composite_residual",
                         "composite_guarded")
    assert len(set(names)) == len(names)
    for s in SPECS:
        assert s.label and s.description and registry.get(s.name) is s


@pytest.mark.parametrize("spec", SPECS, ids=[s.name for s in SPECS])
@pytest.mark.parametrize("n_terminals", [3, 4])
def test_every_registered_model_passes_the_checker(spec, n_terminals):
    ctx = _context(spec, n_terminals)
    check_model(lambda: spec.build(ctx), seed=n_terminals)


class _StaleCasadi(CompositeModel):
    """A mutant: its CasADi B keeps alpha = 1 whatever the parameters say."""

    def B_casadi(self, y, p=None):
        import casadi as ca

        p = self._p(p)
        return super().B_casadi(y, ca.vertcat(1.0, p[1:]))


class _ResetKeepsData(LeastSquaresModel):
    """A mutant: reset changes the roles but keeps the buffered samples."""

    def reset(self, held=None, mated=None):
        n, Yd, U, head = self.n_samples_, self._Ydot.copy(), self._U.copy(), self._head
        super().reset(held, mated)
        self.n_samples_, self._Ydot, self._U, self._head = n, Yd, U, head
        return self


@pytest.mark.parametrize("mutant, match", [
    (lambda: _StaleCasadi(3, 0, gamma=0.5, N_e=10), "B_casadi"),
    (lambda: _ResetKeepsData(3, 0, N_e=10), "after reset"),
])
def test_the_checker_catches_a_broken_model(mutant, match):
    with pytest.raises(ModelCheckError, match=match):
        check_model(mutant)


@pytest.mark.parametrize("spec", SPECS, ids=[s.name for s in SPECS])
def test_the_mpc_runs_with_every_registered_model(spec):
    """A short TM against each model's own prediction (the plant is the model): the solver
    succeeds, the inputs stay in the box, the held terminal approaches its goal, and the
    model's parameters reach the solver (the NLP has n_params of them)."""
    model = spec.build(_context(spec))
    cfg = MpcConfig(N=8)
    mpc = TmMpc(_geom(obstacles=((0.0, -0.3, 0.05),)), model, 1 / 30, cfg)
    goal = Y0[0] + np.array([0.03, -0.02, 0.1])
    model.reset(held=0, mated=())
    mpc.start(goal)
    assert mpc.problem().form.n_model_p == model.n_params
    y, dist = Y0.copy(), [np.linalg.norm(Y0[0, :2] - goal[:2])]
    for _ in range(15):
        s = mpc.control(y)
        assert s.ok, s.status
        assert np.all(np.abs(s.u) <= np.array(cfg.u_high) + 1e-9)
        y_next = model.step(y.ravel(), s.u, 1 / 30).reshape(y.shape)
        model.update(((y_next - y) * 30).ravel(), s.u, y.ravel())
        y = y_next
        dist.append(np.linalg.norm(y[0, :2] - goal[:2]))
    assert dist[-1] < 0.5 * dist[0], dist


def test_the_mpc_refuses_a_model_whose_roles_changed_without_a_new_start():
    model = RigidBodyModel(3, 0)
    mpc = TmMpc(_geom(), model, 1 / 30, MpcConfig(N=4))
    mpc.start(Y0[0])
    model.reset(held=1)
    with pytest.raises(RuntimeError, match="start"):
        mpc.control(Y0)


def test_a_model_without_a_casadi_form_is_refused_by_the_mpc():
    from dlonid.models import PredictYdotModel

    class Affine:
        def predict_ydot(self, y, u):
            return np.zeros(y.shape)

    with pytest.raises(TypeError, match="B_casadi"):
        TmMpc(_geom(), PredictYdotModel(Affine(), 3, 0), 1 / 30, MpcConfig(N=4)).start(Y0[0])


def test_an_unknown_model_is_refused_with_the_registered_ones_listed():
    with pytest.raises(UnknownModelError, match="registered models: rigid, least_squares"):
        registry.get("elastic")
    with pytest.raises(UnknownModelError):
        make_model("elastic", 3, 0, InstallConfig(), 10)
    with pytest.raises(ValueError, match="unknown model 'elastic'; registered models"):
        InstallConfig(models=["rigid", "elastic"])
    assert issubclass(UnknownModelError, ConfigError)
    ok = StudyConfig(name="s", dlon="paper3", install={"models": list(registry.installable())})
    assert ok.install.models == list(registry.installable())


def test_run_install_refuses_an_unknown_model_with_exit_2(tmp_path):
    r = CliRunner().invoke(cli, ["-q", "run-install", "--study", "smoke", "--workdir",
                                 str(tmp_path), "--model", "elastic"])
    assert r.exit_code == 2 and "elastic" in r.output and "composite_guarded" in r.output
    r = CliRunner().invoke(cli, ["-q", "run-install", "--study", "smoke", "--workdir",
                                 str(tmp_path), "--set", "install.models=[elastic]"])
    assert r.exit_code == 2 and "registered models: rigid" in r.output, r.output
    assert not (tmp_path / "install" / "metrics.json").exists()


def test_a_spec_that_needs_an_artifact_must_say_how_to_load_it():
    with pytest.raises(ValueError, match="load and an example"):
        registry.ModelSpec("x", "X", lambda ctx: RigidBodyModel(3, 0),
                           needs=frozenset({"artifact"}))
    with pytest.raises(ValueError, match="unknown needs"):
        registry.ModelSpec("x", "X", lambda ctx: RigidBodyModel(3, 0),
                           needs=frozenset({"dataset"}))
    spec = registry.ModelSpec("rigid", "X", lambda ctx: RigidBodyModel(3, 0))
    with pytest.raises(ValueError, match="already registered"):
        registry.register(spec)


def test_backends_are_a_registry():
    assert tuple(backends()) == ("rti", "rti_hpipm", "fatrop", "ipopt")
    assert get_backend("rti").real_time and not get_backend("fatrop").real_time
    with pytest.raises(ConfigError, match="registered: rti, rti_hpipm, fatrop, ipopt"):
        get_backend("acados")


@pytest.mark.parametrize("spec", SPECS, ids=[s.name for s in SPECS])
def test_the_mpc_predicts_with_the_model_it_is_given(spec):
    """The plan's predicted poses are the model's own Euler rollout under the planned inputs
    (converged solver, so the shooting gaps are closed): the NLP's dynamics are the model's
    B(y) with its current parameters, for a model fed data and with a mated terminal."""
    rng = np.random.default_rng(2)
    model = spec.build(_context(spec))
    model.reset(held=0, mated=[2])  # held 0: the terminal the example SINDy model was fitted on
    for _ in range(12):  # online data, so alpha and B_ls are not their initial values
        y, u = Y0.ravel() + rng.normal(0, 0.02, 9), rng.uniform(-0.05, 0.05, 3)
        model.update(model.predict_ydot(y, u) + rng.normal(0, 0.01, 9), u, y)
    mpc = TmMpc(_geom(obstacles=((0.0, -0.3, 0.05),)), model, 1 / 30,
                MpcConfig(N=6, backend="fatrop"))
    mpc.start(Y0[0] + np.array([0.03, -0.02, 0.1]))
    s = mpc.control(Y0)
    assert s.ok, s.status
    y = Y0.ravel().copy()
    for k in range(6):
        y = model.step(y, s.plan[k], 1 / 30)
        np.testing.assert_allclose(s.Y[k + 1], y.reshape(3, 3)[[0, 1]], atol=1e-7,
                                   err_msg=f"stage {k + 1}")


def test_every_row_eval_composite_writes_is_a_registered_model_or_variant(smoke_dataset):
    """Table II takes each row's label from the registry: eval-composite names no model the
    registry does not know (with either alpha schedule, and with the SINDy row)."""
    from dlonid.config import CompositeConfig
    from dlonid.dataset import read_dataset
    from dlonid.evaluate.composite import evaluate_composite
    from dlonid.models.sindy_offline import _example

    ds = read_dataset(smoke_dataset)
    known = registry.table_labels()
    sindy = _example(ds.n_terminals, ds.held_terminal, np.random.default_rng(0))
    for schedule in ("fixed", "decay"):
        cfg = CompositeConfig(horizon_s=2.5, gamma_rule="fixed", alpha_schedule=schedule)
        rows = evaluate_composite(ds, cfg, sindy=sindy).models
        assert set(rows) <= set(known), set(rows) - set(known)
        assert "sindy" in rows and f"composite_{'decay' if schedule == 'fixed' else 'fixed'}" \
            in rows


def test_the_config_validates_backends_against_the_registry():
    """``mpc.backend`` is checked against the registry (no Literal to keep in step with it)."""
    from pydantic import ValidationError

    for name in backends():
        assert MpcConfig(backend=name).backend == name
    with pytest.raises(ValidationError, match="unknown MPC backend 'acados'; registered: rti"):
        MpcConfig(backend="acados")


def test_registry_get_names_the_kind_and_the_registered_parts():
    """Every registry's lookup of an unknown name is one ConfigError, worded from its kind
    (exit 2 at the CLI), and the lookup of a registered name is its spec."""
    from dataclasses import dataclass

    from dlonid.registry import Registry

    @dataclass(frozen=True)
    class Part:
        name: str
        build: object = None

    reg: Registry[Part] = Registry("widget", ())
    a = reg.register(Part("a"))
    reg.register(Part("b"))
    assert reg.get("a") is a
    with pytest.raises(ConfigError, match=r"unknown widget 'c'; registered: a, b"):
        reg.get("c")
    with pytest.raises(ConfigError, match=r"unknown MPC backend 'nope'; registered: "):
        get_backend("nope")

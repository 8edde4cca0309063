"""Realistic sensing for run-install: latency and marker dropout on the measured terminal
poses, and what the controller does with a late or missing measurement
(docs/methods.md#sensing).

A measurement passes through three stages, in the order a marker tracker produces it:

1. **noise** — Gaussian pose noise, drawn by :meth:`DlonSim.observe` from the run's own rng
   (``install.noise``; unchanged, so a run with the other stages off is the same run as before);
2. **dropout** (:class:`GilbertDropout`) — each terminal's marker is lost in bursts: a two-state
   Markov chain per terminal (Gilbert model) with stationary probability ``rate`` of being
   missing and mean burst length ``burst`` control periods;
3. **latency** (:class:`Latency`) — the measurement reaches the controller ``periods`` control
   periods after it was taken.

The stages are parts of a :class:`~dlonid.registry.Registry` like the models and the MPC
backends (:class:`SensingSpec`, :func:`register`, :data:`SENSING_MODULES`): adding one is a
module defining the stage (``apply(y, valid) -> (y, valid)``) and a builder from the sensing
config, one :func:`register` call, its path in :data:`SENSING_MODULES`, and the setting that
turns it on in :class:`~dlonid.config.install.SensingConfig`. The stages act in registry
order; a stage whose setting is off is not built (its builder returns None), so it draws no
random numbers.

:class:`PoseTracker` turns what arrives into what the controller reads (the same for every
model):

- a terminal whose pose is missing gets the model's one-step prediction from the controller's
  previous pose estimate and the input applied since (``y + dt B(y) u``; with nothing held,
  u = 0: its last valid pose). The MPC, SELECT and the settle test read this estimate, never a
  NaN;
- with latency and ``compensation = "model"`` (default) the delayed measurement is predicted
  forward over the inputs applied since it was taken (a Smith predictor with the current
  model); ``"none"`` gives the stale measurement to the controller as it is;
- the model's online sample ydot = (y_k - y_{k-1}) / dt is formed from two *measured* captures
  paired with the input applied between them; a sample where either capture misses a terminal
  is skipped (its difference is undefined), so the model never learns from a prediction;
- :attr:`PoseTracker.valid` says which terminals were measured in the current estimate: the
  loop takes no mate decision on a missing held-terminal pose.

With a **state filter** (:class:`StateFilter`, from the estimator's registry spec: ``kalman``,
:mod:`dlonid.models.kalman`) the delivered captures go through it instead: it predicts over
the input applied between two captures with the current model and corrects with the seen
terminals (none seen: predict only); the controller's estimate is the filtered capture
(predicted forward over the latency as above) and the online sample is the difference of two
filtered captures, skipped as above when either capture missed a terminal (the filter's
``feeds`` may restrict it to one of the two; the other is then as without a filter).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Protocol

import numpy as np

from dlonid.registry import Registry

if TYPE_CHECKING:
    from dlonid.config.install import SensingConfig
    from dlonid.models.base import OutputModel

#: salt of the sensing rng stream: ``default_rng([seed, SENSING_STREAM])`` is independent of the
#: noise stream ``default_rng(seed)``, which keeps its draws whether or not dropout is on
SENSING_STREAM = 0x5E45


@dataclass
class GilbertDropout:
    """Marker dropout in bursts: per terminal a good/bad Markov chain, stepped once per period.

    Parameters
    ----------
    n_terminals : markers tracked.
    rate : stationary probability that a terminal's pose is missing, in [0, 1).
    burst : mean length of a missing burst, control periods (>= 1).
    rng : the sensing stream.

    The transition probabilities follow: leaving a burst p_exit = 1 / burst, entering one
    p_enter = rate p_exit / (1 - rate), so that p_enter / (p_enter + p_exit) = rate. The chains
    start in their stationary distribution.
    """

    n_terminals: int
    rate: float
    burst: float
    rng: np.random.Generator
    missing_: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        if not 0 <= self.rate < 1 or self.burst < 1:
            raise ValueError(f"dropout needs 0 <= rate < 1 and burst >= 1, got {self.rate}, "
                             f"{self.burst}")
        self.missing_ = self.rng.random(self.n_terminals) < self.rate

    @property
    def p_exit(self) -> float:
        return 1.0 / self.burst

    @property
    def p_enter(self) -> float:
        return self.rate * self.p_exit / (1.0 - self.rate)

    def apply(self, y: np.ndarray, valid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Step every chain once; (y (n_t, 3), valid (n_t,)) -> the same with lost markers."""
        r = self.rng.random(self.n_terminals)
        self.missing_ = np.where(self.missing_, r >= self.p_exit, r < self.p_enter)
        return y, valid & ~self.missing_


@dataclass
class Latency:
    """Measurements arrive ``periods`` control periods late (the first one is repeated until
    the pipeline is full: the DLON is at rest at the start)."""

    periods: int
    queue_: deque = field(init=False)

    def __post_init__(self) -> None:
        if self.periods < 0:
            raise ValueError(f"latency must be >= 0 periods, got {self.periods}")
        self.queue_ = deque(maxlen=self.periods + 1)

    def apply(self, y: np.ndarray, valid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if not self.queue_:
            self.queue_.extend([(y, valid)] * self.periods)
        self.queue_.append((y, valid))
        return self.queue_[0]


class Stage(Protocol):
    """A sensing stage: what it does to one period's measurement."""

    def apply(self, y: np.ndarray, valid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(y (n_t, 3), valid (n_t,) bool) -> the same as the next stage receives them."""
        ...


#: The modules that register the shipped sensing stages, in the order the stages act.
SENSING_MODULES: tuple[str, ...] = ("dlonid.control.sensing",)


@dataclass(frozen=True)
class SensingSpec:
    """One registered sensing stage.

    Attributes
    ----------
    name : what the stage is called in listings.
    build : ``build(sensing_cfg, n_terminals, rng)`` -> the stage, or None when its setting
        is off (then it is not built and draws nothing from the sensing stream).
    description : one line for listings.
    """

    name: str
    build: Callable[[SensingConfig, int, np.random.Generator], Stage | None]
    description: str = ""


_REGISTRY: Registry[SensingSpec] = Registry("sensing stage", SENSING_MODULES)
#: Add a SensingSpec (its module calls this once, at import); ValueError for a taken name.
register = _REGISTRY.register


def stages() -> dict[str, SensingSpec]:
    """Every registered stage by name, in the order the stages act."""
    return _REGISTRY.loaded()


def _dropout(c: SensingConfig, n: int, rng: np.random.Generator) -> Stage | None:
    return GilbertDropout(n, c.dropout_rate, c.dropout_burst, rng) if c.dropout_rate > 0 \
        else None


def _latency(c: SensingConfig, n: int, rng: np.random.Generator) -> Stage | None:
    return Latency(c.latency_periods) if c.latency_periods else None


register(SensingSpec("dropout", _dropout, "marker dropout in bursts (sensing.dropout_rate, "
                     "dropout_burst)"))
register(SensingSpec("latency", _latency, "measurements late by sensing.latency_periods"))


def build_stages(cfg: SensingConfig, n_terminals: int, seed: int) -> list[Stage]:
    """The enabled sensing stages after the noise, in order, on their own rng stream."""
    rng = np.random.default_rng([seed, SENSING_STREAM])
    built = (spec.build(cfg, n_terminals, rng) for spec in stages().values())
    return [s for s in built if s is not None]


class StateFilter(Protocol):
    """A filter of the stacked poses (d = 3 n_t) at capture time (:mod:`dlonid.models.kalman`).

    Attributes
    ----------
    x_ : (d,) the current estimate.
    feeds : what reads the filtered poses: ``both`` (the controller's state and the model's
        online samples), ``state`` (the state only; the samples are raw differences) or
        ``samples`` (the samples only; the state is the measurement, as without a filter).
    """

    x_: np.ndarray
    feeds: str

    def start(self, z: np.ndarray) -> None:
        """Initialise on the first, complete capture z (d,)."""
        ...

    def predict(self, step: Callable[[np.ndarray], np.ndarray]) -> None:
        """Advance over one period; ``step`` maps a state (d,) to the model's next one."""
        ...

    def update(self, z: np.ndarray, seen: np.ndarray) -> None:
        """Correct with the components ``seen`` (d,) bool of the capture z (d,)."""
        ...


class PoseTracker:
    """What the controller reads, from what the sensor delivers (see the module docstring).

    Parameters
    ----------
    cfg : the sensing settings.
    n_terminals : terminals of the DLON.
    dt : control period, s.
    seed : the run seed (the sensing stream is derived from it).
    state_filter : a filter of the delivered captures (module docstring), or None: the
        measurement is the estimate (the paper's).

    Attributes
    ----------
    y_ : (n_t, 3) the controller's current pose estimate (finite).
    valid : (n_t,) bool, terminals whose pose in ``y_`` comes from a measurement.
    sample_ : (ydot (3 n_t,), u (3,), y (3 n_t,)) or None: the model's online sample from the
        last two measured captures, None when it is undefined.
    n_periods_, n_incomplete_ : periods ingested, and those with a marker missing.
    """

    def __init__(self, cfg: SensingConfig, n_terminals: int, dt: float, seed: int,
                 state_filter: StateFilter | None = None) -> None:
        self.cfg, self.n_t, self.dt, self.seed = cfg, n_terminals, dt, seed
        self.stages: list[Stage] = []
        self.filter = state_filter
        self.active = cfg.latency_periods > 0 or cfg.dropout_rate > 0 or \
            state_filter is not None
        self.y_ = np.zeros((n_terminals, 3))
        self.valid = np.ones(n_terminals, bool)
        self.sample_: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self._prev: tuple[np.ndarray, np.ndarray] | None = None  # last delivered capture
        self._u: deque = deque(maxlen=cfg.latency_periods + 1)  # inputs, newest last
        self.n_periods_ = self.n_incomplete_ = 0

    def start(self, y: np.ndarray) -> np.ndarray:
        """The first measurement of a run (all markers seen): builds the stages."""
        self.stages = build_stages(self.cfg, self.n_t, self.seed)
        self._u.extend([np.zeros(3)] * (self.cfg.latency_periods + 1))
        valid = np.ones(self.n_t, bool)
        for s in self.stages:
            if isinstance(s, Latency):
                s.apply(y, valid)
        self._prev = (y, valid)
        self.y_, self.valid = y, valid
        if self.filter is not None:
            self.filter.start(y.ravel())
        return y

    def ingest(self, y: np.ndarray, u: np.ndarray, model: OutputModel | None) -> np.ndarray:
        """One control period: ``y`` (n_t, 3) the measurement taken now (with noise), ``u``
        the input applied over the period that just ended (zeros when nothing was held),
        ``model`` the current output model (None: nothing held, poses predicted constant).
        Returns the new estimate ``y_``."""
        self._u.append(np.asarray(u, float))
        self.n_periods_ += 1
        if not self.active:  # the paper's loop: the measurement is the estimate
            self.sample_ = None if self._prev is None else (
                ((y - self._prev[0]) / self.dt).ravel(), self._u[-1], self._prev[0].ravel())
            self._prev = (y, self.valid)
            self.y_ = y
            return y
        meas, valid = y, np.ones(self.n_t, bool)
        for s in self.stages:
            meas, valid = s.apply(meas, valid)
        # the input applied between the previous delivered capture and this one
        L = self.cfg.latency_periods
        u_cap = self._u[-1 - L]
        prev_y, prev_valid = self._prev if self._prev is not None else (meas, valid)
        both_seen = valid.all() and prev_valid.all()
        self._prev = (meas, valid)
        f = self.filter
        feeds = f.feeds if f is not None else "state"
        # the difference the model learns from: of two filtered captures, or of the raw ones
        a, b = self._filter_step(f, meas, valid, u_cap, model) if f is not None else (
            prev_y, meas)
        learn_from = (a, b) if f is not None and feeds != "state" else (prev_y, meas)
        self.sample_ = (((learn_from[1] - learn_from[0]) / self.dt).ravel(), u_cap,
                        learn_from[0].ravel()) if both_seen else None
        fresh = b if f is not None and feeds != "samples" else meas
        if L and self.cfg.latency_compensation == "model":
            for uj in list(self._u)[-L:]:  # inputs applied since the capture, oldest first
                fresh = self._step(fresh, uj, model)
        if f is not None and feeds != "samples":
            self.y_ = fresh  # a missing terminal: the filter's prediction
        else:  # missing terminals: one model step from the previous estimate
            pred = self._step(self.y_, self._u[-1], model)
            self.y_ = np.where(valid[:, None], fresh, pred)
        self.valid = valid
        self.n_incomplete_ += int(not valid.all())
        return self.y_

    def _filter_step(self, f: StateFilter, meas: np.ndarray, valid: np.ndarray,
                     u_cap: np.ndarray, model: OutputModel | None
                     ) -> tuple[np.ndarray, np.ndarray]:
        """Advance the state filter ``f`` by one capture: predict over ``u_cap`` (the input
        applied since the previous capture), correct with the seen terminals ``valid`` of
        ``meas`` (n_t, 3). Returns the filtered previous and current captures, (n_t, 3) each."""
        n = self.n_t
        x_prev = f.x_.reshape(n, 3).copy()
        f.predict(lambda x: self._step(x.reshape(n, 3), u_cap, model).ravel())
        f.update(meas.ravel(), np.repeat(valid, 3))
        return x_prev, f.x_.reshape(n, 3).copy()

    def _step(self, y: np.ndarray, u: np.ndarray, model: OutputModel | None) -> np.ndarray:
        if model is None or not np.any(u):
            return y.copy()
        return model.step(y.ravel(), u, self.dt).reshape(self.n_t, 3)

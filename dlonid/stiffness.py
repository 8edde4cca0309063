"""The stiff-DLO property (paper SI, SIII-A): a unique stable state for fixed terminal poses.

:func:`check_stiff_dlo` measures it the way the paper defines a StDLO: hold one terminal fixed,
start the DLON from random joint perturbations about its rest shape, let it go, and require every
free terminal to come back to within ``tol_m`` of the same equilibrium within ``settle_s`` and
stay there (checked over a further ``hold_s``: an oscillating DLON that merely passes near the
equilibrium at ``settle_s`` does not settle). The paper's definition is about positions; the
free terminals' headings are measured too (a connector on a soft, dragging lead turns back more
slowly than it returns), and bounded only if a heading tolerance ``tol_rad`` is given. The
equilibrium is the rest shape held at the same pose (no spring is loaded there, so it is a
stationary state; the check also simulates it and records how far it drifts). A DLON that
diverges fails, with the reason recorded; nothing is raised for a failing DLON.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from dlonid.config import DlonConfig, SimConfig
from dlonid.errors import DivergenceError, InputError
from dlonid.sim.model import sim_model
from dlonid.sim.simulator import DlonSim

#: How long the unperturbed rest shape is simulated to confirm it is stationary, s.
DRIFT_S = 2.0
#: Samples per second of the settle curve (its resolution of the settle time).
SAMPLE_HZ = 10


@dataclass(frozen=True)
class StDloResult:
    """The outcome of :func:`check_stiff_dlo`.

    Attributes
    ----------
    passed : every perturbation settled within ``tol_m`` by ``settle_s`` and stayed there until
        ``settle_s + hold_s`` (and nothing diverged).
    deviations_m : (n_perturbations,) worst free-terminal distance from the equilibrium over
        [``settle_s``, ``settle_s + hold_s``], m (NaN after a divergence).
    initial_deviations_m : (n_perturbations,) the same at the start: how far the perturbation
        moved the free terminals, m.
    settle_times_s : (n_perturbations,) first time from which the worst distance stays within
        ``tol_m`` until ``settle_s + hold_s``, s; NaN if it is not within at the end.
    angle_deviations_rad : (n_perturbations,) worst free-terminal angle error at the end.
    heading_deviations_rad : (n_perturbations,) worst free-terminal |heading error| over
        [``settle_s``, ``settle_s + hold_s``], rad (NaN after a divergence); bounded by
        ``tol_rad`` when it is given.
    equilibrium : (n_terminals, 3) the equilibrium terminal poses [x, y, theta] (m, rad).
    curves_m : (n_perturbations, (settle_s + hold_s) * SAMPLE_HZ + 1) worst free-terminal
        distance from the equilibrium at t = 0, 1 / SAMPLE_HZ, ..., settle_s + hold_s, m (NaN
        after a divergence).
    equilibrium_drift_m : how far the free terminals of the unperturbed rest shape moved in
        ``DRIFT_S`` (a stationary state: ~0).
    reason : why it failed ("" when passed).
    """

    passed: bool
    deviations_m: np.ndarray
    initial_deviations_m: np.ndarray
    settle_times_s: np.ndarray
    angle_deviations_rad: np.ndarray
    equilibrium: np.ndarray
    curves_m: np.ndarray
    equilibrium_drift_m: float
    reason: str
    settings: dict = field(default_factory=dict)
    heading_deviations_rad: np.ndarray = field(default_factory=lambda: np.zeros(0))

    @property
    def worst_m(self) -> float:
        """Worst deviation over the perturbations after ``settle_s``, m (inf after a
        divergence)."""
        d = self.deviations_m
        return float(np.inf) if d.size == 0 or np.isnan(d).any() else float(d.max())

    @property
    def worst_heading_rad(self) -> float:
        """Worst heading deviation over the perturbations after ``settle_s``, rad (inf after a
        divergence)."""
        d = self.heading_deviations_rad
        return float(np.inf) if d.size == 0 or np.isnan(d).any() else float(d.max())

    def deviation_at(self, t_s: float) -> np.ndarray:
        """(n_perturbations,) worst free-terminal distance at the sample nearest ``t_s``, m."""
        n = self.curves_m.shape[1] - 1
        i = min(max(int(round(t_s * SAMPLE_HZ)), 0), n)
        return self.curves_m[:, i]

    def summary(self) -> dict:
        """JSON-ready fields (lists and floats)."""
        return {"passed": self.passed, "reason": self.reason, "worst_m": self.worst_m,
                "deviations_m": self.deviations_m.tolist(),
                "initial_deviations_m": self.initial_deviations_m.tolist(),
                "settle_times_s": self.settle_times_s.tolist(),
                "angle_deviations_rad": self.angle_deviations_rad.tolist(),
                "heading_deviations_rad": self.heading_deviations_rad.tolist(),
                "worst_heading_rad": self.worst_heading_rad,
                "equilibrium_drift_m": self.equilibrium_drift_m, **self.settings}


def _free_distance(y: np.ndarray, y_eq: np.ndarray, free: list[int]) -> tuple[float, float]:
    """(worst position distance m, worst |angle| error rad) of the free terminals."""
    d = np.hypot(*(y[free, :2] - y_eq[free, :2]).T).max()
    a = np.abs(y[free, 2] - y_eq[free, 2]).max()
    return float(d), float(a)


def _settle_curve(sim: DlonSim, y_eq: np.ndarray, free: list[int], settle_s: float
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Step for ``settle_s`` with nothing commanded; (worst distance, worst |heading error|)
    per sample, t = 0 included."""
    rate = sim.sim.rate_hz
    n = max(1, int(round(settle_s * SAMPLE_HZ)))
    per = [int(round((i + 1) * settle_s * rate / n)) - int(round(i * settle_s * rate / n))
           for i in range(n)]
    curve = [_free_distance(sim.observe(), y_eq, free)]
    for steps in per:
        sim.step(None, steps)
        curve.append(_free_distance(sim.observe(), y_eq, free))
    dist, ang = np.array(curve).T
    return dist, ang


def _settle_time(curve: np.ndarray, tol_m: float) -> float:
    """First sample time from which ``curve`` (at SAMPLE_HZ) stays within ``tol_m``; NaN if its
    last sample is not."""
    above = np.flatnonzero(curve > tol_m)
    if above.size and above[-1] == curve.size - 1:
        return math.nan
    first = 0 if not above.size else above[-1] + 1
    return float(first / SAMPLE_HZ)


def check_stiff_dlo(dlon: DlonConfig, sim_cfg: SimConfig, *, held: int = 0,
                    n_perturbations: int = 3, amplitude_rad: float = 0.15,
                    settle_s: float = 10.0, tol_m: float = 0.002, hold_s: float | None = None,
                    tol_rad: float | None = None, seed: int = 0) -> StDloResult:
    """Is ``dlon`` a stiff DLON? Its free terminals return to one equilibrium after perturbations.

    Parameters
    ----------
    dlon, sim_cfg : the DLON and the physics settings it is simulated with.
    held : the terminal held fixed (at its rest-shape pose) throughout.
    n_perturbations : random starts; each draws every joint angle uniformly from
        rest ± ``amplitude_rad`` (clipped to 95 % of the joint's limit).
    settle_s : time allowed to come back, s (the paper's definition: 10 s).
    tol_m : allowed distance of every free terminal from the equilibrium from ``settle_s`` on, m.
    hold_s : how long after ``settle_s`` it must stay within ``tol_m``, s (default
        ``settle_s / 2``).
    tol_rad : if given, every free terminal's heading must also stay within this of the
        equilibrium's over the same window, rad (None: headings are measured, not bounded).
    seed : seed of the perturbations.

    Returns
    -------
    StDloResult; ``passed`` is False (with ``reason``) if any perturbation stays farther than
    ``tol_m`` or the simulation diverges.
    """
    hold_s = settle_s / 2 if hold_s is None else hold_s
    if (n_perturbations < 1 or settle_s <= 0 or tol_m <= 0 or amplitude_rad <= 0 or hold_s < 0
            or tol_rad is not None and not tol_rad > 0):
        raise InputError("check_stiff_dlo needs n_perturbations >= 1, positive settle_s, "
                         "tol_m and amplitude_rad, hold_s >= 0 and a positive tol_rad")
    end_s = settle_s + hold_s
    i_settle = int(round(settle_s * SAMPLE_HZ))
    model = sim_model(dlon, sim_cfg)
    if not 0 <= held < model.n_terminals:
        raise InputError(f"held terminal {held}: the DLON has {model.n_terminals} terminals")
    free = [t for t in range(model.n_terminals) if t != held]
    limits = np.array([model.links[i].limit for i in model.joint_links])
    rng = np.random.default_rng(seed)
    n = n_perturbations
    dev, dev0, times, ang, head = (np.full(n, np.nan) for _ in range(5))
    curves = np.full((n, max(1, int(round(end_s * SAMPLE_HZ))) + 1), np.nan)
    settings = {"held": held, "n_perturbations": n, "amplitude_rad": amplitude_rad,
                "settle_s": settle_s, "hold_s": hold_s, "tol_m": tol_m, "tol_rad": tol_rad,
                "seed": seed}
    y_eq, drift, reason = np.full((model.n_terminals, 3), np.nan), math.nan, ""
    with DlonSim(model, sim_cfg) as sim:
        try:
            y_eq = sim.reset(hold=held)
            curve, _ = _settle_curve(sim, y_eq, free, min(settle_s, DRIFT_S))
            drift = float(curve.max())
            for i in range(n):
                dq = np.clip(rng.uniform(-amplitude_rad, amplitude_rad, model.n_joints),
                             -0.95 * limits, 0.95 * limits)
                sim.reset(q=model.rest_q + dq, hold=held, hold_pose=y_eq[held])
                curve, heading = _settle_curve(sim, y_eq, free, end_s)
                curves[i], ang[i], head[i] = curve, heading[-1], heading[i_settle:].max()
                dev0[i], dev[i] = curve[0], curve[i_settle:].max()
                times[i] = _settle_time(curve, tol_m)
        except DivergenceError as exc:
            reason = f"diverged: {exc}"
    if not reason and drift > tol_m:
        reason = (f"the rest shape is not stationary: its free terminals moved {drift * 1e3:.2f}"
                  f" mm in {min(settle_s, DRIFT_S):g} s")
    if not reason and np.nanmax(dev) > tol_m:
        worst = int(np.nanargmax(dev))
        reason = (f"perturbation {worst} is still {dev[worst] * 1e3:.2f} mm from the equilibrium "
                  f"after {settle_s:g} s (worst over {settle_s:g}-{end_s:g} s; tolerance "
                  f"{tol_m * 1e3:g} mm)")
    if not reason and tol_rad is not None and np.nanmax(head) > tol_rad:
        worst = int(np.nanargmax(head))
        reason = (f"perturbation {worst}: a free terminal's heading is still {head[worst]:.4f} "
                  f"rad from the equilibrium's after {settle_s:g} s (worst over {settle_s:g}-"
                  f"{end_s:g} s; heading tolerance {tol_rad:g} rad)")
    return StDloResult(passed=not reason, deviations_m=dev, initial_deviations_m=dev0,
                       settle_times_s=times, angle_deviations_rad=ang, equilibrium=y_eq,
                       curves_m=curves, equilibrium_drift_m=drift, reason=reason,
                       settings=settings, heading_deviations_rad=head)

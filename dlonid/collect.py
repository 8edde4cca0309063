"""Stage ``collect`` (paper SIII-A, docs/methods.md#collection): simulated trajectories -> a
dataset.

Per trajectory: reset to the same initial configuration, hold one terminal, apply a constant u
drawn uniformly from the box U for ``duration_s`` at the simulation rate, record terminal poses
and joint angles, low-pass filter them (zero-phase), take central differences of the filtered y,
downsample to ``sample_rate_hz``, drop a random trim at the start (a distinct initial state per
trajectory) and keep a fixed length.

:func:`simulate_trajectory` is a pure function (configs, index, seed) -> arrays, so any executor
can run it; :func:`collect` runs it over local processes (the default) or a Dask cluster
(docs/architecture.md#executors: ``executor="dask"``, a scheduler address or a local ``Client()``),
with a resumable
store. The arrays do not depend on the executor or the number of workers.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.signal import butter, sosfiltfilt

from dlonid.atomic import write_json
from dlonid.config import (
    CollectConfig,
    DlonConfig,
    FilterConfig,
    SimConfig,
    Study,
    config_sha256,
)
from dlonid.dataset import (
    INPUT_NAMES,
    MAX_DATASET_BYTES,
    Dataset,
    TrajectoryStore,
    assign_splits,
    output_names,
    write_dataset,
)
from dlonid.errors import ConfigError
from dlonid.executor import describe, open_executor
from dlonid.locks import exclusive
from dlonid.paths import check_final_paths, check_output_dir
from dlonid.progress import progress as progress_lines
from dlonid.protocol import protocol_draws, protocol_summary
from dlonid.provenance import provenance
from dlonid.sim.model import sim_model
from dlonid.sim.simulator import DlonSim
from dlonid.stages import ExecutorOptions

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class CollectJob:
    """Everything that determines the arrays of a collection (picklable, for workers)."""

    dlon: DlonConfig
    sim: SimConfig
    collect: CollectConfig
    seed: int

    def key(self) -> str:
        """Hash of everything that determines the arrays (not ``jobs``)."""
        c = self.collect.model_dump(mode="json")
        c.pop("jobs")
        return config_sha256({"dlon": self.dlon.model_dump(mode="json"),
                              "sim": self.sim.model_dump(mode="json"), "collect": c,
                              "seed": self.seed, "schema": 1})


def trajectory_seed(seed: int, index: int) -> int:
    """The seed of trajectory ``index`` of a collection seeded ``seed`` (independent streams)."""
    return int(np.random.SeedSequence([seed, index]).generate_state(1, np.uint64)[0])


def decimation(sim_rate_hz: int, sample_rate_hz: int) -> int:
    """Simulation steps per stored sample; the rates must divide."""
    if sim_rate_hz % sample_rate_hz:
        raise ConfigError(f"collect.sample_rate_hz ({sample_rate_hz}) must divide sim.rate_hz "
                          f"({sim_rate_hz})")
    return sim_rate_hz // sample_rate_hz


def n_stored_steps(collect: CollectConfig) -> int:
    return int(math.floor(collect.stored_duration_s * collect.sample_rate_hz + 1e-9))


#: The most memory a collection may need (bytes): its dataset, twice (stacked, then written),
#: plus each worker's recording at the simulation rate with its filtered copies. It equals the
#: dataset reader's limit (:data:`dlonid.dataset.schema.MAX_DATASET_BYTES`).
MAX_COLLECT_BYTES = MAX_DATASET_BYTES
#: Cost of one simulation step of the default DLON, s (README: 1.6 s per 15 s trajectory at
#: 240 Hz, bench/bench_collect.py); only for the time stated in messages.
STEP_COST_S = 4.5e-4


def estimate(job: CollectJob, jobs: int = 1) -> tuple[float, float]:
    """(bytes of memory, seconds of one core) a collection needs, from its sizes alone."""
    model = sim_model(job.dlon, job.sim)
    c = job.collect
    n_sim = c.duration_s * job.sim.rate_hz + 1
    n_t, n_x = model.n_terminals, 3 + model.n_joints
    per_traj = n_sim * (3 * n_t + n_x) * 8 * 5  # y, x, their filtered copies, ydot
    stored = c.n_trajectories * max(c.stored_duration_s * c.sample_rate_hz, 0)
    dataset = stored * (6 * n_t + 3 + n_x) * 8
    return 2 * dataset + min(jobs, c.n_trajectories) * per_traj, \
        c.n_trajectories * n_sim * STEP_COST_S


def check_size(job: CollectJob, jobs: int = 1, where: str = "collect",
               fields: tuple[str, str] = ("collect.n_trajectories", "collect.duration_s")
               ) -> None:
    """Refuse (ConfigError, before anything is allocated) a collection whose memory estimate
    exceeds :data:`MAX_COLLECT_BYTES`; the message, prefixed ``where``, states the estimate
    and names the two ``fields`` (count, duration) that set the trajectories' size."""
    need, seconds = estimate(job, jobs)
    if need > MAX_COLLECT_BYTES:
        c = job.collect
        raise ConfigError(
            f"{where}: {fields[0]} ({c.n_trajectories}) x {fields[1]} "
            f"({c.duration_s:g} s) at sim.rate_hz ({job.sim.rate_hz}) would need about "
            f"{need / 2**30:.3g} GiB of memory (and {seconds / 3600:.3g} core-hours), above "
            f"the limit of {MAX_COLLECT_BYTES / 2**30:.3g} GiB; collect fewer or shorter "
            "trajectories")


def _sos(filt: FilterConfig, rate_hz: float) -> np.ndarray:
    return butter(filt.order, filt.cutoff_hz, fs=rate_hz, output="sos")


def smooth_and_differentiate(y: np.ndarray, filt: FilterConfig, rate_hz: float
                             ) -> tuple[np.ndarray, np.ndarray]:
    """The low-pass filter and the derivative of collect (and of ``dlonid import``).

    Parameters
    ----------
    y : (n, ...) samples at ``rate_hz`` along axis 0 (angles unwrapped).
    filt : the Butterworth filter (order, cut-off in Hz), applied forwards and backwards
        (zero phase, ``scipy.signal.sosfiltfilt``).
    rate_hz : the samples' rate, Hz (the cut-off must lie below half of it).

    Returns
    -------
    y_f, ydot : the filtered samples and their central differences (``numpy.gradient``,
        one-sided at the ends), same shape as y, units of y and y per second.
    """
    y_f = sosfiltfilt(_sos(filt, rate_hz), y, axis=0)
    return y_f, np.gradient(y_f, 1.0 / rate_hz, axis=0)


def process_recording(y: np.ndarray, x: np.ndarray, trim_s: float, collect: CollectConfig,
                      sim_rate_hz: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Filter, differentiate, downsample and trim one recording.

    Parameters
    ----------
    y : (n_sim, 3 n_t) terminal poses at the simulation rate, theta unwrapped.
    x : (n_sim, n_x) state at the simulation rate.
    trim_s : seconds dropped at the start.

    Returns
    -------
    y, ydot, x at the sample rate, each (n_stored_steps, ...).
    """
    y_f, ydot = smooth_and_differentiate(y, collect.filter, sim_rate_hz)
    x_f = sosfiltfilt(_sos(collect.filter, sim_rate_hz), x, axis=0)
    idx = _stored_index(trim_s, collect, sim_rate_hz)
    return y_f[idx], ydot[idx], x_f[idx]


def _stored_index(trim_s: float, collect: CollectConfig, sim_rate_hz: int) -> np.ndarray:
    """Indices (at the simulation rate) of the stored samples after a trim of ``trim_s``."""
    step = decimation(sim_rate_hz, collect.sample_rate_hz)
    start = int(round(trim_s * sim_rate_hz))
    return start + step * np.arange(n_stored_steps(collect))


def simulate_trajectory(job: CollectJob, index: int) -> dict[str, np.ndarray]:
    """Simulate and process trajectory ``index``: a pure function of (job, index).

    A fresh physics world is built for it, so the arrays do not depend on which process ran it
    or what it ran before.

    Returns
    -------
    dict with ``y``, ``ydot`` (n_steps, 3 n_t), ``x`` (n_steps, 3 + n_joints), ``u`` (3,),
    ``trim_s`` and ``traj_seed`` (scalars).
    """
    c, s = job.collect, job.sim
    seed = trajectory_seed(job.seed, index)
    rng = np.random.default_rng(seed)
    u = rng.uniform(np.array(c.u_low), np.array(c.u_high))
    trim = float(rng.uniform(*c.trim_s))
    model = sim_model(job.dlon, s)
    n_sim = int(round(c.duration_s * s.rate_hz))
    base, u_steps = protocol_draws(c, seed, u, n_sim, s.rate_hz)
    h = c.held_terminal
    ys = np.empty((n_sim + 1, model.n_terminals, 3))
    qs = np.empty((n_sim + 1, model.n_joints))
    with DlonSim(model, s) as sim:
        sim.reset(base_pose=base, hold=h)
        ys[0], qs[0] = sim.observe(), sim.joint_angles()
        for k in range(1, n_sim + 1):
            sim.step(u_steps[k - 1])
            ys[k], qs[k] = sim.observe(), sim.joint_angles()
    # x is the true state; y is what a camera would measure (optional Gaussian noise).
    x = np.concatenate([ys[:, h, :], qs], axis=1)
    std = np.array([c.noise.pos_std_m, c.noise.pos_std_m, c.noise.rot_std_rad])
    y = (ys + rng.normal(size=ys.shape) * std).reshape(n_sim + 1, -1)
    y_s, ydot_s, x_s = process_recording(y, x, trim, c, s.rate_hz)
    out_u: np.ndarray = u
    if c.u_segment_s > 0:
        # sample k's input is the one acting from k on; filtered like y, so that the held
        # terminal's filtered rate equals it across a switch (the filter is linear)
        u_rec = np.concatenate([u_steps, u_steps[-1:]], axis=0)
        out_u = sosfiltfilt(_sos(c.filter, s.rate_hz), u_rec, axis=0)[
            _stored_index(trim, c, s.rate_hz)]
    # the scalars as 0-d arrays, as a resumed trajectory's .npz gives them back
    return {"y": y_s, "ydot": ydot_s, "x": x_s, "u": out_u,
            "trim_s": np.array(trim, np.float64), "traj_seed": np.array(seed, np.uint64)}


def _worker_run(job: CollectJob, index: int) -> tuple[int, dict[str, np.ndarray]]:
    return index, simulate_trajectory(job, index)


ProgressFn = Callable[[int, int], None]


def run_trajectories(job: CollectJob, indices: list[int], jobs: int,
                     on_done: Callable[[int, dict[str, np.ndarray]], None],
                     executor: str = "local", scheduler: str | None = None) -> None:
    """Run ``simulate_trajectory`` for ``indices`` on ``jobs`` workers of ``executor``
    (:func:`dlonid.executor.open_executor`); ``on_done`` is called in this process, in
    completion order, for each result (the caller stores it). At most twice the workers'
    slots are in flight, so an interrupt loses little."""
    with open_executor(executor, jobs, scheduler, n_tasks=len(indices)) as ex:
        for i, r in ex.imap_unordered(_worker_run, ((job, i) for i in indices)):
            on_done(i, r)


def assemble(job: CollectJob, results: dict[int, dict[str, np.ndarray]],
             attrs: dict) -> Dataset:
    """Stack per-trajectory arrays (in index order) into a Dataset with splits."""
    n = job.collect.n_trajectories
    order = [results[i] for i in range(n)]
    model = sim_model(job.dlon, job.sim)
    n_steps = n_stored_steps(job.collect)
    return Dataset(
        y=np.stack([r["y"] for r in order]),
        ydot=np.stack([r["ydot"] for r in order]),
        u=np.stack([np.broadcast_to(r["u"], (n_steps, 3)) for r in order]),
        t=np.arange(n_steps) / job.collect.sample_rate_hz,
        split=assign_splits(n, job.collect.splits, job.seed),
        n_terminals=model.n_terminals, held_terminal=job.collect.held_terminal,
        sample_rate_hz=float(job.collect.sample_rate_hz),
        output_names=output_names(model.n_terminals), input_names=INPUT_NAMES,
        x=np.stack([r["x"] for r in order]),
        state_names=(f"x{job.collect.held_terminal}", f"y{job.collect.held_terminal}",
                     f"theta{job.collect.held_terminal}") + model.joint_names,
        traj_seed=np.array([r["traj_seed"] for r in order], dtype=np.uint64),
        trim_s=np.array([r["trim_s"] for r in order]),
        attrs={**attrs, "sim_rate_hz": job.sim.rate_hz},
    )


def collect(study: Study, store: TrajectoryStore, *, jobs: int = 1,
            progress: ProgressFn | None = None, attrs: dict | None = None,
            executor: str = "local", scheduler: str | None = None) -> Dataset:
    """Collect the study's dataset, reusing the trajectories already in ``store``.

    Parameters
    ----------
    study : the loaded study (its ``collect``, ``sim`` and DLON).
    store : an opened store keyed by :meth:`CollectJob.key`; finished trajectories are saved
        there as they complete, so an interrupted run resumes.
    jobs : worker processes (local, or of a local Dask cluster).
    executor, scheduler : where trajectories run (:func:`open_executor`).
    progress : called with (done, total) after each trajectory.
    attrs : provenance attributes for the dataset.
    """
    cfg = study.config
    job = CollectJob(dlon=study.dlon, sim=cfg.sim, collect=cfg.collect, seed=cfg.seed)
    decimation(cfg.sim.rate_hz, cfg.collect.sample_rate_hz)
    check_size(job, jobs, str(study.path))
    n = cfg.collect.n_trajectories
    results: dict[int, dict[str, np.ndarray]] = {}
    for i in sorted(store.done()):
        if i < n and (r := store.load(i)) is not None:
            results[i] = r
    if results:
        log.info("resuming: %d of %d trajectories already collected", len(results), n)
    total = n
    if progress:
        progress(len(results), total)

    def on_done(i: int, r: dict[str, np.ndarray]) -> None:
        store.save(i, r)
        results[i] = r
        if progress:
            progress(len(results), total)

    run_trajectories(job, [i for i in range(n) if i not in results], jobs, on_done,
                     executor=executor, scheduler=scheduler)
    return assemble(job, results, attrs or {})


# ----------------------------------------------------------------------------- the stage
@dataclass(frozen=True)
class CollectOptions(ExecutorOptions):
    """What ``dlonid collect`` takes besides the study (:mod:`dlonid.stages`): where the
    trajectories run."""


@dataclass
class CollectResult:
    """The collected dataset and the run's record (``collect.json``)."""

    dataset: Dataset
    seed: int
    jobs: int
    wall_s: float
    path: Path | None = None  # where write() put the dataset
    stiff_dlo: dict | None = None  # StDloResult.summary() of the study's DLON, or None

    def write(self, workdir: Path) -> Path:
        """``WORKDIR/dataset.h5`` (the artifact) and ``WORKDIR/collect.json``."""
        ds = self.dataset
        self.path = path = Path(workdir) / "dataset.h5"
        write_dataset(path, ds)
        write_json(Path(workdir) / "collect.json", {
            "dataset": str(path), "n_trajectories": ds.n_trajectories, "n_steps": ds.n_steps,
            "n_terminals": ds.n_terminals, "split_counts": [int((ds.split == s).sum())
                                                             for s in range(3)],
            "wall_time_s": round(self.wall_s, 2), "jobs": self.jobs,
            "config_sha256": ds.attrs["config_sha256"], "seed": self.seed,
            "protocol": protocol_summary(ds.attrs), "stiff_dlo": self.stiff_dlo,
        })
        return path

    def summary(self) -> str:
        ds = self.dataset
        return (f"wrote {self.path}: {ds.n_trajectories} trajectories x {ds.n_steps} samples "
                f"at {ds.sample_rate_hz:g} Hz ({self.wall_s:.1f} s)")


def stiff_dlo_summary(study: Study) -> dict:
    """The stiff-DLO check (:func:`dlonid.stiffness.check_stiff_dlo`, the paper's definition
    and its defaults) of the study's DLON held at collect's held terminal, seeded by the
    study's seed: a few seconds of simulation, run here so that the report, which shows it,
    stays fast and simulates nothing."""
    from dlonid.stiffness import check_stiff_dlo

    cfg = study.config
    res = check_stiff_dlo(study.dlon, cfg.sim, held=cfg.collect.held_terminal, seed=cfg.seed)
    return res.summary()


def run_collect(study: Study, workdir: Path, options: CollectOptions) -> CollectResult:
    """The collect stage: simulate the study's trajectories (resuming from
    ``WORKDIR/.collect-partial/``) and write ``dataset.h5`` and ``collect.json``, under the
    work directory's collect lock (one collect per work directory)."""
    cfg = study.config
    out = check_output_dir(Path(workdir))
    job = CollectJob(study.dlon, cfg.sim, cfg.collect, cfg.seed)
    decimation(cfg.sim.rate_hz, cfg.collect.sample_rate_hz)
    check_size(job, cfg.collect.jobs, str(study.path))
    check_final_paths([out / "dataset.h5", out / "collect.json"])
    with exclusive(out / ".collect.lock", "collect"):
        store = TrajectoryStore(out / ".collect-partial", job.key()).open()
        log.info("collecting %d trajectories of %s (%s) on %s into %s",
                 cfg.collect.n_trajectories, study.dlon.name, study.path,
                 describe(options.executor, cfg.collect.jobs, options.scheduler), out)
        t0 = time.monotonic()
        with progress_lines("collect", quiet=options.quiet) as update:
            ds = collect(study, store, jobs=cfg.collect.jobs, progress=update,
                         attrs=provenance(study.resolved(), cfg.seed, study=cfg.name),
                         executor=options.executor, scheduler=options.scheduler)
        stiff = stiff_dlo_summary(study)
        result = CollectResult(ds, cfg.seed, cfg.collect.jobs, time.monotonic() - t0,
                               stiff_dlo=stiff)
        result.write(out)
        store.remove()  # after the dataset is in place: an interruption keeps the store
    return result

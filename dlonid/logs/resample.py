"""From a log's irregular samples to a dataset's uniform trajectories (docs/log-format.md#method).

Per trajectory of the log:

1. **Gaps.** A sample is missing when any of its pose values is NaN (a dropped marker); those
   rows are removed. Between consecutive valid samples, a step longer than ``max_gap_s`` splits
   the trajectory into segments; shorter steps (dropped frames, short NaN bursts) are bridged
   by the interpolation of step 2. A gap is counted when the step exceeds 1.5 times the log's
   median step.
2. **Resampling.** Headings are unwrapped (``numpy.unwrap`` over the valid samples), then every
   pose column is linearly interpolated onto a uniform grid at ``m F_c`` (``m`` = the log's
   median rate over F_c, rounded, at least 1), starting at the segment's first sample; the
   commanded u is held from the last command at or before each grid time (zero-order hold).
3. **Filter and differentiate** at ``m F_c`` with collect's own function
   (:func:`dlonid.collect.smooth_and_differentiate`: the study's zero-phase Butterworth,
   central differences); without commanded u, u is the held terminal's filtered velocity.
4. **Downsample** by ``m`` to F_c, leave ``edge_s`` out at both ends of each segment (the
   filter's end transients; 0 by default) and cut the rest into consecutive pieces of the
   dataset's length; the remainder of a segment (and a segment shorter than one piece) is
   dropped and counted.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from dlonid.collect import smooth_and_differentiate
from dlonid.config import FilterConfig
from dlonid.errors import DataError
from dlonid.logs.format import LogTrajectory

#: A step between valid samples longer than this many median steps counts as a gap.
GAP_FACTOR = 1.5


@dataclass
class Counts:
    """What the import did to the log's samples (reported and stored in the dataset attrs)."""

    rows: int = 0
    nan_rows: int = 0
    gaps_bridged: int = 0
    gaps_split: int = 0
    segments: int = 0
    segments_too_short: int = 0
    pieces: int = 0
    samples_dropped: int = 0  # at F_c: segment remainders and too-short segments

    def as_dict(self) -> dict[str, int]:
        return dict(self.__dict__)


@dataclass
class Piece:
    """One dataset trajectory cut from a log trajectory: arrays at F_c, (n_steps, ...)."""

    source: str
    t0: float  # the log time of its first sample, s
    y: np.ndarray
    ydot: np.ndarray
    u: np.ndarray
    held: int
    static: frozenset[int] = field(default_factory=frozenset)
    split: int | None = None


def median_step(trajs: list[LogTrajectory]) -> float:
    """The log's median time step over every trajectory's valid samples, s."""
    steps = [np.diff(tr.t[np.isfinite(tr.y).all(axis=1)]) for tr in trajs]
    steps = [s for s in steps if s.size]
    if not steps:
        raise DataError("the log has no trajectory with two valid samples (rows with every "
                        "pose value present)")
    return float(np.median(np.concatenate(steps)))


def oversampling(step_s: float, rate_hz: float, filt: FilterConfig) -> int:
    """m: the internal rate m F_c closest to the log's rate (at least F_c); the filter's
    cut-off must lie below half of it."""
    m = max(1, round(1.0 / (step_s * rate_hz)))
    if filt.cutoff_hz >= m * rate_hz / 2:
        raise DataError(f"the log's rate ({1 / step_s:.3g} Hz) resamples to {m * rate_hz:g} Hz, "
                        f"too slow for the study's filter cut-off {filt.cutoff_hz:g} Hz (it "
                        f"must be below half the rate); log faster or lower "
                        "collect.filter.cutoff_hz")
    return m


def _segments(t: np.ndarray, max_gap_s: float, step: float, counts: Counts) -> list[slice]:
    dt = np.diff(t)
    counts.gaps_bridged += int(((dt > GAP_FACTOR * step) & (dt <= max_gap_s)).sum())
    cuts = np.flatnonzero(dt > max_gap_s) + 1
    counts.gaps_split += int(cuts.size)
    edges = [0, *cuts.tolist(), t.size]
    return [slice(a, b) for a, b in zip(edges[:-1], edges[1:], strict=True)]


def _resample(t: np.ndarray, y: np.ndarray, u: np.ndarray | None, fs: float
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """(grid, y on it, u on it): linear interpolation of y, zero-order hold of u."""
    n = int(np.floor((t[-1] - t[0]) * fs + 1e-6)) + 1
    grid = t[0] + np.arange(n) / fs
    yg = np.empty((n, y.shape[1]))
    for j in range(y.shape[1]):
        yg[:, j] = np.interp(grid, t, y[:, j])
    ug = None
    if u is not None:
        k = np.clip(np.searchsorted(t, grid + 1e-9 / fs, side="right") - 1, 0, t.size - 1)
        ug = u[k]
    return grid, yg, ug


def process_trajectory(tr: LogTrajectory, *, rate_hz: float, m: int, step_s: float,
                       n_steps: int, filt: FilterConfig, max_gap_s: float,
                       counts: Counts, edge: int = 0) -> list[Piece]:
    """The dataset pieces of one log trajectory (module docstring, steps 1-4); ``edge``
    samples (at F_c) at both ends of every segment are left out of the pieces."""
    valid = np.isfinite(tr.y).all(axis=1)
    counts.rows += int(tr.t.size)
    counts.nan_rows += int((~valid).sum())
    t, y = tr.t[valid], tr.y[valid].copy()
    u = None if tr.u is None else tr.u[valid]
    if t.size == 0:
        return []
    y[:, 2::3] = np.unwrap(y[:, 2::3], axis=0)
    fs = m * rate_hz
    need = (n_steps + 2 * edge - 1) * m + 1  # samples at fs for one piece and the edges
    pad = 3 * (2 * -(-filt.order // 2) + 1)  # sosfiltfilt's default padding (order/2 sections)
    pieces = []
    for seg in _segments(t, max_gap_s, step_s, counts):
        counts.segments += 1
        grid, yg, ug = _resample(t[seg], y[seg], None if u is None else u[seg], fs)
        if grid.size < max(need, pad + 1):
            counts.segments_too_short += 1
            counts.samples_dropped += (grid.size - 1) // m + 1
            continue
        y_f, ydot = smooth_and_differentiate(yg, filt, fs)
        h = 3 * tr.held
        ug = ydot[:, h:h + 3] if ug is None else ug
        n_out = (grid.size - 1) // m + 1
        k = max(0, n_out - 2 * edge) // n_steps
        counts.samples_dropped += n_out - k * n_steps
        for p in range(k):
            idx = (edge + p * n_steps + np.arange(n_steps)) * m
            pieces.append(Piece(tr.name, float(grid[idx[0]]), y_f[idx], ydot[idx], ug[idx],
                                tr.held, tr.static, tr.split))
    counts.pieces += len(pieces)
    return pieces


__all__ = ["Counts", "Piece", "median_step", "oversampling", "process_trajectory"]

"""The collection protocol of ``collect`` (docs/methods.md#collection): the initial junction
pose and the inputs of one trajectory, and a dataset's protocol read back from its recorded
config.

The paper's protocol is one initial pose and one constant u per trajectory
(``initial_pose_spread`` = 0, ``u_segment_s`` = 0); the options exist to make the rigid-body
terms of fit-sindy's library identifiable (docs/methods.md#identifiable-protocol).
"""

from __future__ import annotations

import json

import numpy as np

from dlonid.config import CollectConfig


def protocol_draws(c: CollectConfig, traj_seed: int, u0: np.ndarray, n_sim: int,
                   sim_rate_hz: int) -> tuple[np.ndarray, np.ndarray]:
    """The initial junction pose and the per-step inputs of one trajectory.

    With ``initial_pose_spread`` = 0 and ``u_segment_s`` = 0 (the paper's protocol) this is
    ``initial_pose`` and ``u0`` on every step. The draws come from a stream of their own (a
    child of the trajectory's seed), so the trajectory's u_0, trim and noise are those of the
    paper's protocol whatever these settings are.

    Parameters
    ----------
    c : the collect config.
    traj_seed : :func:`trajectory_seed` of this trajectory.
    u0 : (3,) the first segment's input [v_x, v_y, ω_z] (m/s, rad/s).
    n_sim : simulation steps of the trajectory.

    Returns
    -------
    base : (3,) junction pose [x, y, θ] (m, rad) at the start.
    u_steps : (n_sim, 3) the input applied in each simulation step.
    """
    rng = np.random.default_rng(np.random.SeedSequence([traj_seed, 0x9207]))
    spread = np.asarray(c.initial_pose_spread, dtype=float)
    base = np.asarray(c.initial_pose, dtype=float) + rng.uniform(-1, 1, 3) * spread
    if c.u_segment_s <= 0:
        return base, np.broadcast_to(u0, (n_sim, 3))
    per = max(1, int(round(c.u_segment_s * sim_rate_hz)))
    n_seg = -(-n_sim // per)
    segs = rng.uniform(np.array(c.u_low), np.array(c.u_high), (n_seg, 3))
    segs[0] = u0
    return base, np.repeat(segs, per, axis=0)[:n_sim]


def protocol_summary(attrs: dict) -> dict:
    """The collection protocol of a dataset, from the study config its attributes record
    (``attrs["config"]``, a dict or its JSON): the initial-pose spread [m, m, rad], the u
    segment length (s) and whether they are the paper's (one initial pose, one constant u per
    trajectory). A dataset recorded before these settings existed had the paper's protocol."""
    cfg = attrs.get("config")
    if isinstance(cfg, str):
        try:
            cfg = json.loads(cfg)
        except ValueError:
            cfg = None
    c = cfg.get("collect") if isinstance(cfg, dict) else None
    c = c if isinstance(c, dict) else {}
    spread = [float(v) for v in c.get("initial_pose_spread", (0.0, 0.0, 0.0))]
    seg = float(c.get("u_segment_s", 0.0))
    return {"initial_pose_spread": spread, "u_segment_s": seg,
            "paper": not any(spread) and seg == 0}


__all__ = ["protocol_draws", "protocol_summary"]

"""What dlonid's Optuna studies share (fit-maps' two networks, fit-sindy's λ and T).

Every trial k (k = the number of trials finished or running when it starts) gets its own
sampler seed, derived from (root seed, study code, k), and a fresh seeded sampler: the
suggestions depend only on the seed and the trials in the storage, not on the process, so an
interrupted study, re-run, continues exactly as it would have gone on. A trial cut short is
left RUNNING (a kill) or told FAIL (an interrupt); :func:`fail_orphans`, called by the one run
holding the stage's lock before it starts, marks the RUNNING ones FAIL, and the same k is then
redone with the same seed.
"""

from __future__ import annotations

import functools
import inspect
import logging
from collections.abc import Callable
from typing import Any

import numpy as np
import optuna
from optuna.trial import TrialState

from dlonid.interrupts import deferred

log = logging.getLogger("dlonid")

#: Stable per-study codes for seed derivation (never ``hash()``, which is salted).
ROLE_CODES = {"h": 1, "H": 2, "sindy": 3, "calibrate": 11}
FINISHED = (TrialState.COMPLETE, TrialState.PRUNED)
ACTIVE = (TrialState.RUNNING, TrialState.WAITING)


def trial_seeds(seed: int, role: str, k: int) -> tuple[int, int]:
    """(sampler seed, training seed) of trial index ``k`` of study ``role`` (a ROLE_CODES key)."""
    s = np.random.SeedSequence([seed, ROLE_CODES[role], k]).generate_state(2)
    return int(s[0]), int(s[1] % 2**31)


def trial_index(trials: list[optuna.trial.FrozenTrial]) -> tuple[int, int]:
    """(finished trials, index k of the next trial) of a study's trials."""
    n_done = sum(t.state in FINISHED for t in trials)
    return n_done, n_done + sum(t.state in ACTIVE for t in trials)


def _signals_held(method: Callable[..., Any]) -> Callable[..., Any]:
    @functools.wraps(method)
    def held(*args: Any, **kwargs: Any) -> Any:
        with deferred():
            return method(*args, **kwargs)
    return held


class SignalSafeStorage(optuna.storages.RDBStorage):
    """An RDBStorage whose every call runs with signals held (:func:`~dlonid.interrupts.deferred`).

    A SIGINT or SIGTERM raised inside SQLAlchemy while it fetches rows leaves a cursor on a
    closed connection, and SQLAlchemy then logs "Error closing cursor" with a traceback (seen
    in CI); held, the signal is raised as soon as the database call has returned, so the
    stage still stops within one query and the database is left consistent."""


# Every method, the private ones too: Optuna's _CachedStorage (between a Study and its
# RDBStorage) reads trials through ``_get_trials`` and creates them through ``_create_new_trial``.
for _name, _member in list(vars(optuna.storages.RDBStorage).items()):
    if inspect.isfunction(_member) and not _name.startswith("__"):
        setattr(SignalSafeStorage, _name, _signals_held(_member))


@functools.lru_cache(maxsize=8)
def storage(url: str) -> optuna.storages.RDBStorage:
    """The Optuna storage at ``url``, one per process and URL (opening one costs ~0.5 s)."""
    # A generous lock timeout: several worker processes may write one SQLite file.
    with deferred():
        return SignalSafeStorage(url, engine_kwargs={"connect_args": {"timeout": 120}})


def fail_orphans(study: optuna.Study) -> int:
    """Mark the trials a killed run left RUNNING (or WAITING) as FAIL; returns how many.

    Call only while holding the stage's lock, before any trial of this run starts: a RUNNING
    trial then can only be a dead one."""
    st = study._storage
    n = 0
    for t in study.get_trials(deepcopy=False, states=ACTIVE):
        st.set_trial_state_values(t._trial_id, TrialState.FAIL)
        log.info("%s: trial %d was interrupted; marked FAIL, it will be redone",
                 study.study_name, t.number)
        n += 1
    return n

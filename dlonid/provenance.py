"""Provenance of an artifact: versions, git commit, config hash, seed, time."""

from __future__ import annotations

import datetime as _dt
import os
import platform
import subprocess
from importlib import metadata
from pathlib import Path
from typing import Any

import dlonid
from dlonid.config import config_sha256

_PACKAGES = ("numpy", "scipy", "h5py", "pybullet", "pydantic", "torch", "optuna", "pysindy",
             "casadi")


def git_commit(cwd: Path | None = None) -> str:
    """The repository's HEAD commit (with ``-dirty`` when the tree has changes), or ``""``."""
    root = Path(cwd or Path(dlonid.__file__).resolve().parent.parent)
    try:
        sha = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True,
                             text=True, timeout=5, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"],
                               cwd=root, capture_output=True, text=True, timeout=5).stdout
    except (OSError, subprocess.SubprocessError):
        return ""
    return sha + ("-dirty" if dirty.strip() else "")


def package_versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for name in _PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            continue
    return out


def created_utc() -> str:
    """Now, as ``YYYY-MM-DDTHH:MM:SSZ`` -- or the time ``SOURCE_DATE_EPOCH`` gives (the
    reproducible-builds convention), so two runs can produce the same bytes."""
    epoch = os.environ.get("SOURCE_DATE_EPOCH", "").strip()
    when = (_dt.datetime.fromtimestamp(int(epoch), _dt.UTC) if epoch.isdigit()
            else _dt.datetime.now(_dt.UTC))
    return when.strftime("%Y-%m-%dT%H:%M:%SZ")


def provenance(config: dict[str, Any], seed: int, **extra: Any) -> dict[str, Any]:
    """Root attributes recording where an artifact came from (docs/architecture.md#provenance)."""
    return {
        "dlonid_version": dlonid.__version__,
        "git_commit": git_commit(),
        "created_utc": created_utc(),
        "config": config,
        "config_sha256": config_sha256(config),
        "seed": seed,
        "package_versions": package_versions(),
        **extra,
    }


def dataset_provenance(study: Any, path: Path, ds: Any, **extra: Any) -> dict[str, Any]:
    """Provenance of a stage that read the dataset ``ds`` at ``path`` (a loaded
    :class:`~dlonid.config.Study`): also the dataset's path and its config's SHA-256."""
    return provenance(study.resolved(), study.config.seed, study=study.config.name,
                      dataset=str(path), dataset_config_sha256=ds.attrs.get("config_sha256", ""),
                      **extra)

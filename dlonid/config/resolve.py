"""The one rule that turns a config name or path into a file.

A reference to a config (``--study``, ``--dlon``, ``--problem``, ``--targets``; a study's
``dlon:`` and ``install.problems``; a problem's ``dlon:``) is either a **name** or a **path**:

* a **name** (no ``/``, no ``.yaml``/``.yml`` suffix), e.g. ``paper3``, is the file
  ``<configs>/<kind>/NAME.yaml``, where ``<configs>`` is ``$DLONID_CONFIGS`` when that is set,
  else the configs shipped inside the package (``dlonid/configs/``, package data, so an installed
  wheel finds them as an editable checkout does). The current directory is not searched: a
  ``configs/`` folder that happens to lie there is not picked up behind the user's back;
* a **path** (it has a ``/`` or ends in ``.yaml``/``.yml``): absolute, it is used as given;
  relative, it is looked up against the current directory, else against the folder of the
  config file that names it (``base``). So a study's ``dlon:`` and ``install.problems`` resolve
  against the study's folder, and a problem's ``dlon:`` against the *problem's* folder, whoever
  reads them (run-install, the report, ``show``, ``config-hash``).

A user's own configs are named by path (or collected in a folder given as ``$DLONID_CONFIGS``).
"""

from __future__ import annotations

import os
from importlib import resources
from pathlib import Path
from typing import Literal

from dlonid.config.dlon import DlonConfig
from dlonid.config.install import ProblemConfig
from dlonid.config.loading import load_model, read_yaml
from dlonid.errors import ConfigError
from dlonid.paths import safe_child

#: The folders of ``<configs>``: one per kind of config file.
ConfigKind = Literal["study", "dlon", "problems", "calibrate", "suite", "robustness"]
KINDS: tuple[str, ...] = ("study", "dlon", "problems", "calibrate", "suite", "robustness")
SUFFIXES = (".yaml", ".yml")


def shipped_configs() -> Path:
    """The configs shipped with the package (``dlonid/configs/``): the studies, DLONs,
    problems and calibrations the documentation names."""
    return Path(str(resources.files("dlonid") / "configs"))


def configs_dir() -> Path:
    """Where a config *name* is looked up: ``$DLONID_CONFIGS`` when set (a folder with the
    ``study/``, ``dlon/``, ``problems/`` and ``calibrate/`` sub-folders), else
    :func:`shipped_configs`."""
    env = os.environ.get("DLONID_CONFIGS")
    return Path(env) if env else shipped_configs()


def is_path(ref: str | os.PathLike[str]) -> bool:
    """Whether ``ref`` is a path (a ``/`` or a YAML suffix) rather than a config name."""
    s = str(ref)
    return Path(s).suffix in SUFFIXES or "/" in s or os.sep in s


def resolve_config_path(ref: str | os.PathLike[str], kind: str, base: Path | None = None
                        ) -> Path:
    """The file a config reference means (module docstring: the one rule).

    Parameters
    ----------
    ref : a config name (``paper3``) or a path (``my/dlon.yaml``).
    kind : the folder of ``<configs>`` a name is looked up in (:data:`KINDS`).
    base : the folder of the config file that holds ``ref`` (None: given on the command
        line); a relative path missing from the current directory is looked up there.

    Returns
    -------
    The path (it may not exist: loading it reports the missing file by name).
    """
    if kind not in KINDS:
        raise ValueError(f"unknown config kind {kind!r}; kinds: {', '.join(KINDS)}")
    if not is_path(ref):
        return safe_child(configs_dir() / kind, f"{ref}.yaml")
    path = Path(ref)
    if base is not None and not path.is_absolute() and not path.exists():
        return base / path
    return path


def load_dlon(ref: str | os.PathLike[str], base: Path | None = None
              ) -> tuple[DlonConfig, Path]:
    """A DLON description and its file, by name or path (``base``: the folder of the config
    file that names it, see :func:`resolve_config_path`)."""
    path = resolve_config_path(ref, "dlon", base)
    return load_model(path, DlonConfig), path


def load_problem_config(ref: str | os.PathLike[str], base: Path | None = None
                        ) -> tuple[ProblemConfig, DlonConfig, Path]:
    """A problem, its DLON and the problem's file: the problem by name or path (``base``: the
    folder of the study that lists it), its ``dlon:`` against the problem file's folder.

    Only the configs are validated here; whether the DLON fits the scene is
    :func:`dlonid.control.run.load_problem`'s check."""
    path = resolve_config_path(ref, "problems", base)
    problem = load_model(path, ProblemConfig)
    dlon, _ = load_dlon(problem.dlon, base=path.parent)
    return problem, dlon, path


def problem_file(name: str, refs: list[str], base: Path | None = None) -> Path:
    """The file of the problem called ``name`` among a study's ``install.problems`` references
    ``refs`` (resolved against the study's folder ``base``), for a reader that knows a run's
    problem by its name only (the report); else the name resolved as a config name."""
    for ref in refs:
        path = resolve_config_path(str(ref), "problems", base)
        try:
            data = read_yaml(path)
        except ConfigError:
            continue
        if isinstance(data, dict) and data.get("name") == name:
            return path
    return resolve_config_path(name, "problems", base)

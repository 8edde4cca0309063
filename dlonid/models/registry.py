"""The model registry: every output-dynamics model that evaluation, run-install, the TM-MPC,
the CLI, the config and the report can name (docs/architecture.md#model-registry).

A model is one module that calls :func:`register` with a :class:`ModelSpec` (its name, its
label, what it needs, and how to build it); the module's path is one line of
:data:`MODEL_MODULES`. Nothing else lists model names: the config validates
``install.models`` against :func:`names`, the CLI offers them as choices, the install loop builds
models through :func:`get` and the report takes labels and order from here. The exception:
eval-composite computes its Table II rows with its own vectorised code (a row per model it
knows); it takes their labels and order from here, and a test fails on a row that is not
registered, but a new model gets a Table II row only when eval-composite is taught it.

An unknown name is an :class:`UnknownModelError` (a ``ConfigError``: exit 2 at the CLI) that
lists the registered ones. A model whose spec says ``closed_loop=False`` (the persistence
baseline) is an open-loop baseline of Table II only: :func:`installable` leaves it out and
:func:`check_installable` refuses it (a :class:`NotInstallableError`), so run-install, its
``--model`` and ``install.models`` never run it.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from dlonid.errors import ConfigError, MissingArtifactError
from dlonid.registry import Registry

if TYPE_CHECKING:  # for the annotations only: the registry imports no config at run time
    from dlonid.config import InstallConfig
    from dlonid.models.base import OutputModel

#: The modules that register the shipped models, in the order tables and figures list them.
#: Adding a model: write its module (it calls :func:`register`) and add its path here.
MODEL_MODULES: tuple[str, ...] = (
    "dlonid.models.rigid",
    "dlonid.models.least_squares",
    "dlonid.models.composite",
    "dlonid.models.sindy_offline",
    "dlonid.models.persistence",
)


class UnknownModelError(ConfigError):
    """A model name that is not registered."""


class NotInstallableError(ConfigError):
    """A registered model that cannot run in closed loop (``ModelSpec.closed_loop`` False)."""


@dataclass(frozen=True)
class Artifact:
    """What a model read from a work directory: the value its ``build`` gets and the SHA-256
    of the files it came from (part of a run's identity: a re-fit artifact redoes the runs)."""

    value: Any
    sha256: str


@dataclass(frozen=True)
class ModelContext:
    """What a model may be built from (each spec reads only the fields it declares in
    ``needs``).

    Attributes
    ----------
    n_terminals : terminals of the DLON.
    held : the terminal held first (``reset`` changes it per manipulation).
    install : the study's ``install`` section (gamma, ls_rcond, ls_lam, ...).
    N_e : least-squares window, samples (``install.n_e_s`` times F_c).
    artifact : what the spec's ``load`` returned for this study (None without a loader).
    """

    n_terminals: int
    held: int
    install: InstallConfig
    N_e: int
    artifact: Any = None


@dataclass(frozen=True)
class ModelSpec:
    """One registered output-dynamics model.

    Attributes
    ----------
    name : the key used in configs, on the command line and in file names (``<problem>.<name>``).
    label : short label for Table III and figures.
    build : ``build(ctx: ModelContext) -> OutputModel``, a fresh model (no I/O).
    needs : what ``build`` reads, documentation and checks: a subset of ``"N_e"``,
        ``"install"`` (its config section) and ``"artifact"`` (then ``load`` is required).
    table_label : label of its Table II row (default: ``label``).
    colour : matplotlib colour of its curves.
    load : ``load(workdir: Path) -> artifact``, reads what the model needs from a work
        directory, raising :class:`~dlonid.errors.MissingArtifactError` naming the command that
        makes it. Called once per run-install, in the parent process.
    description : one line for ``--help`` and the docs.
    variants : (row name, label) of Table II rows that evaluate this model another way
        (e.g. the composite with alpha decaying over the window); listed after it.
    example : ``example(n_terminals, held, rng) -> artifact``, a small artifact of the right
        kind for :func:`~dlonid.models.check.check_model` (required with ``load``).
    files : the work-directory files ``load`` reads (relative paths); their SHA-256 is
        recorded with each run.
    stage : the pipeline stage that makes those files (e.g. ``"fit-sindy"``; required with
        ``load``): a study that runs this model makes run-install wait for that stage
        (:func:`dlonid.stamps.stage_needs`, the Makefile's ``needs.mk``).
    closed_loop : whether the TM-MPC may steer with it (run-install). False: an open-loop
        baseline of Table II only (e.g. persistence, which cannot steer the free terminals);
        :func:`check_installable` refuses it.
    """

    name: str
    label: str
    build: Callable[[ModelContext], OutputModel]
    needs: frozenset[str] = field(default_factory=frozenset)
    table_label: str = ""
    colour: str = "0.4"
    load: Callable[[Path], Any] | None = None
    description: str = ""
    variants: tuple[tuple[str, str], ...] = ()
    example: Callable[[int, int, Any], Any] | None = None
    files: tuple[str, ...] = ()
    stage: str = ""
    closed_loop: bool = True

    def __post_init__(self) -> None:
        bad = set(self.needs) - {"N_e", "install", "artifact"}
        if bad:
            raise ValueError(f"model {self.name!r}: unknown needs {sorted(bad)}")
        parts = (self.load is not None, self.example is not None, bool(self.files),
                 bool(self.stage))
        if any(p != ("artifact" in self.needs) for p in parts):
            raise ValueError(f"model {self.name!r}: a model that needs an artifact has a "
                             "load and an example function and its files, and only such a "
                             "model")

    @property
    def long_label(self) -> str:
        return self.table_label or self.label

    def load_artifact(self, workdir: Path | None) -> Artifact | None:
        """The artifact ``build`` needs, read from ``workdir`` (None if it needs none).

        Raises
        ------
        MissingArtifactError : it is missing (the message names the command that makes it).
        """
        if self.load is None:
            return None
        if workdir is None:
            raise MissingArtifactError(f"model {self.name!r} reads an artifact of the work "
                                       "directory; give a work directory")
        value = self.load(Path(workdir))
        h = hashlib.sha256()
        for rel in self.files:
            h.update(rel.encode() + b"\0" + (Path(workdir) / rel).read_bytes())
        return Artifact(value, h.hexdigest())


_REGISTRY: Registry[ModelSpec] = Registry("model", MODEL_MODULES)
#: Add a ModelSpec (a model module calls this once, at import); ValueError for a taken name.
register = _REGISTRY.register


def _loaded() -> dict[str, ModelSpec]:
    return _REGISTRY.loaded()


def names() -> tuple[str, ...]:
    """The registered model names, in registration order (tables and figures list them so)."""
    return tuple(_loaded())


def specs() -> tuple[ModelSpec, ...]:
    return tuple(_loaded().values())


def get(name: str) -> ModelSpec:
    """The spec of ``name``.

    Raises
    ------
    UnknownModelError : ``name`` is not registered (the message lists the registered ones).
    """
    reg = _loaded()
    if name not in reg:
        raise UnknownModelError(f"unknown model {name!r}; registered models: "
                                f"{', '.join(reg)}")
    return reg[name]


def installable() -> tuple[str, ...]:
    """The models run-install may run (``closed_loop``), in registry order."""
    return tuple(s.name for s in specs() if s.closed_loop)


def check_installable(name: str) -> str:
    """``name`` if run-install may run it (the validator of ``install.models``).

    Raises
    ------
    UnknownModelError : ``name`` is not registered.
    NotInstallableError : it is an open-loop baseline (``closed_loop`` False); the message
        says why and lists the models run-install runs.
    """
    spec = get(name)
    if not spec.closed_loop:
        raise NotInstallableError(
            f"model {name!r} is an open-loop baseline of Table II (eval-composite), not a "
            f"model the TM-MPC can steer with ({spec.description}); run-install runs: "
            f"{', '.join(installable())}")
    return name


def labels() -> dict[str, str]:
    """name -> short label of every registered model."""
    return {s.name: s.label for s in specs()}


def table_labels() -> dict[str, str]:
    """Table II rows: name -> long label of every model, each followed by its variants."""
    out: dict[str, str] = {}
    for s in specs():
        out[s.name] = s.long_label
        out.update(s.variants)
    return out


def colours() -> dict[str, str]:
    """name -> colour of every model and variant (a variant is drawn grey)."""
    out: dict[str, str] = {}
    for s in specs():
        out[s.name] = s.colour
        out.update({v: "0.5" for v, _ in s.variants})
    return out

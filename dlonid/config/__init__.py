"""Typed configs: one pydantic model per stage, loaded from YAML with errors naming file and field.

Defaults live in the shipped configs (``dlonid/configs/``: the study, DLON and problem files);
the models here only say what a valid value is. Unknown keys are refused everywhere
(``extra='forbid'``). One module per concern:

=================  ==========================================================================
``base``           bounded number types and :class:`Strict`, the base of every model
``dlon``           :class:`DlonConfig` (branches, junction, terminals) and :class:`SimConfig`
``collect``        :class:`CollectConfig` (``dlonid collect``)
``maps``           :class:`MapsConfig` (``dlonid fit-maps``)
``sindy``          :class:`SindyConfig` (``dlonid fit-sindy``)
``composite``      :class:`CompositeConfig` (``dlonid eval-composite``)
``install``        :class:`ProblemConfig`, :class:`MpcConfig`, :class:`InstallConfig`
``calibrate``      :class:`CalibrateConfig` (``dlonid calibrate``)
``study``          :class:`StudyConfig`, :class:`Study` and :func:`load_study`
``loading``        YAML reading and validation with errors naming file and field
``resolve``        the one rule from a config name or path to a file
``reference``      docs/configuration.md, generated from the field descriptions
=================  ==========================================================================
"""

from dlonid.config.base import (
    Coord,
    FiniteFloat,
    Jobs,
    NonNegFloat,
    Pose,
    PosFloat,
    PosRange,
    SafeName,
    Strict,
)
from dlonid.config.calibrate import (
    CalibrateConfig,
    CalibrateProtocol,
    CalibrateSearch,
    CalibrateTargets,
    StDloCheckConfig,
)
from dlonid.config.collect import CollectConfig, FilterConfig, NoiseConfig
from dlonid.config.composite import CompositeConfig, GammaValue
from dlonid.config.dlon import (
    Branch,
    BranchMaterial,
    DlonConfig,
    Drag,
    Junction,
    SimConfig,
    Stabiliser,
    Terminal,
)
from dlonid.config.install import (
    InstallConfig,
    InstallModel,
    MpcConfig,
    ObstacleConfig,
    ProblemConfig,
    ReceptacleConfig,
    StallConfig,
    WorkspaceConfig,
)
from dlonid.config.loading import load_model, read_yaml, set_dotted
from dlonid.config.maps import MapsConfig, MapsSearchSpace
from dlonid.config.resolve import (
    KINDS,
    configs_dir,
    is_path,
    load_dlon,
    load_problem_config,
    problem_file,
    resolve_config_path,
    shipped_configs,
)
from dlonid.config.sindy import SindyConfig
from dlonid.config.study import Study, StudyConfig, config_sha256, load_study

__all__ = [
    "KINDS", "Branch", "BranchMaterial", "CalibrateConfig",
    "CalibrateProtocol", "CalibrateSearch", "CalibrateTargets", "CollectConfig",
    "CompositeConfig", "Coord", "DlonConfig", "Drag", "FilterConfig", "FiniteFloat",
    "GammaValue", "InstallConfig", "InstallModel", "Jobs", "Junction", "MapsConfig",
    "MapsSearchSpace", "MpcConfig", "NoiseConfig", "NonNegFloat", "ObstacleConfig", "PosFloat",
    "PosRange", "Pose", "ProblemConfig", "ReceptacleConfig", "SafeName", "SimConfig",
    "SindyConfig", "StallConfig", "StDloCheckConfig", "Stabiliser", "Strict", "Study",
    "StudyConfig", "Terminal", "WorkspaceConfig", "config_sha256", "configs_dir", "is_path",
    "load_dlon",
    "load_model", "load_problem_config", "load_study", "problem_file", "read_yaml",
    "resolve_config_path",
    "set_dotted", "shipped_configs",
]

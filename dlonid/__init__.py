"""dlonid: offline system identification of deformable linear object networks (DLONs).

The stable API, importable from ``dlonid`` itself: the study loader and the config classes a
user composes, the dataset reader and writer, the stage functions (the pure computations and
each stage's ``run_<stage>`` entry point with its options) and the output-dynamics models.
The names are resolved lazily (PEP 562), on first use: ``import dlonid`` stays cheap (the CLI
starts without torch or CasADi) while ``from dlonid import fit_maps`` works. Anything not
listed in ``__all__`` is internal and may change.
"""

from __future__ import annotations

import importlib
from typing import Any

__version__ = "0.1.0"

#: Each public name and the module that defines it (``module:name`` when it is named
#: differently there).
_API: dict[str, str] = {
    # configs (dlonid.config)
    **{name: "dlonid.config" for name in (
        "load_study", "load_dlon", "Study", "StudyConfig", "DlonConfig", "SimConfig",
        "CollectConfig", "MapsConfig", "SindyConfig", "CompositeConfig", "InstallConfig",
        "MpcConfig", "ProblemConfig", "CalibrateConfig", "resolve_config_path",
        "shipped_configs")},
    # datasets
    **{name: "dlonid.dataset" for name in ("Dataset", "read_dataset", "write_dataset")},
    # stages
    # ``collect`` is also the name of its module, which an import of dlonid.collect binds
    # here, so the stage is exported as collect_dataset
    "collect_dataset": "dlonid.collect:collect",
    "fit_maps": "dlonid.maps.fit",
    "fit_sindy": "dlonid.sindy.fit",
    "evaluate_composite": "dlonid.evaluate.composite",
    "install_dlon": "dlonid.control.install",
    "load_problem": "dlonid.control.run",
    # the stages' entry points, run_<stage>(study, workdir, options) (dlonid.stages)
    "STAGES": "dlonid.stages",
    **{name: "dlonid.collect" for name in ("run_collect", "CollectOptions")},
    **{name: "dlonid.maps.stage" for name in ("run_fit_maps", "FitMapsOptions")},
    **{name: "dlonid.sindy.stage" for name in ("run_fit_sindy", "FitSindyOptions")},
    **{name: "dlonid.evaluate.stage" for name in ("run_eval_composite",
                                                   "EvalCompositeOptions")},
    **{name: "dlonid.control.stage" for name in ("run_install", "RunInstallOptions")},
    **{name: "dlonid.calibrate_io" for name in ("run_calibrate", "CalibrateOptions")},
    **{name: "dlonid.report.stage" for name in ("run_report", "ReportOptions")},
    # models
    **{name: "dlonid.models" for name in (
        "OutputModel", "RigidBodyModel", "LeastSquaresModel", "CompositeModel")},
    "SindyModel": "dlonid.sindy.model",
    "build_model": "dlonid.sim.model",
    "sim_model": "dlonid.sim.model",
}

__all__ = ["__version__", *_API]


def __getattr__(name: str) -> Any:
    """Import a public name's module on first use (PEP 562)."""
    where = _API.get(name)
    if where is None:
        raise AttributeError(f"module 'dlonid' has no attribute {name!r}")
    module, _, attr = where.partition(":")
    return getattr(importlib.import_module(module), attr or name)


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_API))

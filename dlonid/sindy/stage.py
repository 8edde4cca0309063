"""The fit-sindy stage (:mod:`dlonid.stages`): the dataset in, ``WORKDIR/sindy/`` out."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from dlonid.config import Study
from dlonid.dataset import read_dataset
from dlonid.locks import exclusive
from dlonid.paths import check_final_paths, check_output_dir, check_sqlite, make_dir, sqlite_url
from dlonid.progress import progress
from dlonid.provenance import dataset_provenance
from dlonid.sindy.fit import SindyResult, check_dataset, fit_sindy
from dlonid.sindy.io import SINDY_FILES, write_artifacts
from dlonid.stages import StageOptions


@dataclass(frozen=True)
class FitSindyOptions(StageOptions):
    """What ``dlonid fit-sindy`` takes besides the study (its overrides are study settings)."""


@dataclass
class FitSindyResult:
    """The fitted model, its rigid-body term and scores (:class:`SindyResult`), with the
    provenance."""

    sindy: SindyResult
    provenance: dict[str, Any] = field(default_factory=dict)
    path: Path | None = None  # the metrics.json write() wrote

    def write(self, workdir: Path) -> Path:
        """``WORKDIR/sindy/``: model.json, the coefficient CSVs, equations.txt, rollout.csv,
        trials.csv, metrics.json (last)."""
        write_artifacts(self.sindy, Path(workdir) / "sindy", {"provenance": self.provenance})
        self.path = Path(workdir) / "sindy" / "metrics.json"
        return self.path

    def summary(self) -> str:
        m = self.sindy.metrics
        return (f"wrote {self.path}: {m['optimizer']} degree {m['degree']}, lambda "
                f"{m['lambda']:.3g}, T {m['threshold']:.3g}, {m['n_terms']} terms; one-step "
                f"(test) {m['one_step']['trans_err_m']:.3g} m / "
                f"{m['one_step']['rot_err_rad']:.3g} rad; f_rb R^2 "
                f"{m['rigid_body']['r2_trans']:.3f} (trans) / {m['rigid_body']['r2_rot']:.3f} "
                f"(rot); {m['tuning']['n_trials']} trials")


def run_fit_sindy(study: Study, workdir: Path, options: FitSindyOptions) -> FitSindyResult:
    """Tune and fit the SINDy model on ``WORKDIR/dataset.h5`` (resuming ``sindy/optuna.db``,
    one fit per folder: ``sindy/.lock``) and write ``WORKDIR/sindy/``."""
    out = check_output_dir(Path(workdir))
    path = out / "dataset.h5"
    ds = read_dataset(path, made_by=options.hint("collect", study))
    cfg = study.config
    sdir = out / "sindy"
    check_sqlite(sdir / "optuna.db", options.hint("fit-sindy", study))
    check_final_paths(sdir / name for name in SINDY_FILES)
    check_dataset(ds, str(path))  # before sindy/ is made
    make_dir(sdir)
    # the lock covers the fit and the writing of its result (a second run waits for neither)
    with exclusive(sdir / ".lock", "fit-sindy"):
        with progress("fit-sindy trials", quiet=options.quiet) as update:
            sindy = fit_sindy(ds, cfg.sindy, cfg.seed, sqlite_url(sdir / "optuna.db"),
                              progress=update, where=str(path))
        result = FitSindyResult(sindy, dataset_provenance(study, path, ds))
        result.write(out)
    return result


__all__ = ["FitSindyOptions", "FitSindyResult", "run_fit_sindy"]

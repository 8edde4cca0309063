"""The fit-maps stage (:mod:`dlonid.stages`): the dataset in, ``WORKDIR/maps/`` out."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from dlonid.config import Study
from dlonid.dataset import read_dataset
from dlonid.errors import DataError
from dlonid.locks import exclusive
from dlonid.maps.fit import MAPS_FILES, MapsResult, fit_maps, write_maps
from dlonid.paths import check_final_paths, check_output_dir, check_sqlite, make_dir
from dlonid.progress import progress
from dlonid.provenance import dataset_provenance
from dlonid.stages import StageOptions


@dataclass(frozen=True)
class FitMapsOptions(StageOptions):
    """What ``dlonid fit-maps`` takes besides the study.

    Attributes
    ----------
    executor, scheduler : where the trials run (:func:`dlonid.maps.fit.tune_both`).
    """

    executor: str = "local"
    scheduler: str | None = None


@dataclass
class FitMapsResult:
    """ĥ, Ĥ and their metrics (:class:`dlonid.maps.fit.MapsResult`) with the provenance."""

    maps: MapsResult
    provenance: dict[str, Any] = field(default_factory=dict)
    path: Path | None = None  # the metrics.json write() wrote

    def write(self, workdir: Path) -> Path:
        """``WORKDIR/maps/``: h.pt, H.pt, trajectory.csv, metrics.json (last)."""
        write_maps(self.maps, Path(workdir) / "maps", self.provenance)
        self.path = Path(workdir) / "maps" / "metrics.json"
        return self.path

    def summary(self) -> str:
        m = self.maps.metrics
        return (f"wrote {self.path}: ĥ {m['h']['params']} params, {m['h']['trans_err_m']:.3g} m"
                f" / {m['h']['rot_err_rad']:.3g} rad; Ĥ {m['H']['params']} params, "
                f"{m['H']['rot_err_rad']:.3g} rad; ĥ(Ĥ(y)) {m['hH']['trans_err_m']:.3g} m / "
                f"{m['hH']['rot_err_rad']:.3g} rad (test split; {m['n_trials']} trials, "
                f"{m['wall_time_s']:.0f} s)")


def run_fit_maps(study: Study, workdir: Path, options: FitMapsOptions) -> FitMapsResult:
    """Tune, train and score ĥ and Ĥ on ``WORKDIR/dataset.h5`` (resuming ``maps/optuna.db``)
    and write ``WORKDIR/maps/``."""
    out = check_output_dir(Path(workdir))
    path = out / "dataset.h5"
    ds = read_dataset(path, made_by=options.hint("collect", study))
    if ds.x is None and ds.attrs.get("imported"):
        raise DataError(f"{path}: imported from {ds.attrs.get('source', '?')} by `dlonid "
                        "import`: measured data have no state /x (joint angles), and fit-maps "
                        "learns the map between the state and the outputs, so it runs on "
                        "simulated datasets only (`dlonid collect`); fit-sindy and "
                        "eval-composite run on this one")
    cfg = study.config
    check_sqlite(out / "maps" / "optuna.db", options.hint("fit-maps", study))
    check_final_paths(out / "maps" / name for name in MAPS_FILES)
    make_dir(out / "maps")
    # the lock covers the fit and the writing of its result (a second run waits for neither)
    with exclusive(out / "maps" / ".lock", "fit-maps"):
        with progress("fit-maps trials", quiet=options.quiet) as update:
            maps = fit_maps(ds, cfg.maps, cfg.seed, out / "maps", progress=update,
                            where=str(path), executor=options.executor,
                            scheduler=options.scheduler, lock=False)
        result = FitMapsResult(maps, dataset_provenance(study, path, ds))
        result.write(out)
    return result


__all__ = ["FitMapsOptions", "FitMapsResult", "run_fit_maps"]

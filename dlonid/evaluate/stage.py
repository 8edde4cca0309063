"""The eval-composite stage (:mod:`dlonid.stages`): the dataset (and fit-sindy's model) in,
``WORKDIR/composite/`` out."""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from dlonid.config import Study
from dlonid.dataset import read_dataset
from dlonid.evaluate.composite import CompositeEvaluation, evaluate_composite
from dlonid.evaluate.io import COMPOSITE_FILES, load_sindy, write_composite
from dlonid.paths import check_final_paths, check_output_dir
from dlonid.progress import progress
from dlonid.provenance import dataset_provenance
from dlonid.stages import StageOptions

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class EvalCompositeOptions(StageOptions):
    """What ``dlonid eval-composite`` takes besides the study (``--gamma`` is a study
    setting: ``composite.gamma`` with ``composite.gamma_rule=fixed``)."""


@dataclass
class EvalCompositeResult:
    """Table II's evaluation (:class:`CompositeEvaluation`) with the provenance."""

    evaluation: CompositeEvaluation
    provenance: dict[str, Any] = field(default_factory=dict)
    path: Path | None = None  # the metrics.json write() wrote

    def write(self, workdir: Path) -> Path:
        """``WORKDIR/composite/``: windows.csv, error_vs_time.csv, gamma_sweep.csv,
        metrics.json (last)."""
        self.path = write_composite(self.evaluation, Path(workdir) / "composite",
                                    self.provenance)
        return self.path

    def model_lines(self) -> list[str]:
        """One line per model: its mean ± std errors."""
        m = self.evaluation.metrics()
        return [f"  {name:<20s} trans {m[name]['trans_mean_m']:.4f} ± "
                f"{m[name]['trans_std_m']:.4f} m   rot {m[name]['rot_mean_rad']:.4f} ± "
                f"{m[name]['rot_std_rad']:.4f} rad" for name in self.evaluation.models]

    def summary(self) -> str:
        m = self.evaluation.metrics()
        beats = "beats" if m["composite_beats_both"] else "does not beat"
        return (f"wrote {self.path}: {m['n_windows']} test windows, N_e {m['n_e']}, "
                f"{m['horizon_steps']} steps, gamma {m['gamma']:g} ({m['gamma_rule']}); "
                f"composite {beats} both constituents in both means")


def run_eval_composite(study: Study, workdir: Path, options: EvalCompositeOptions
                       ) -> EvalCompositeResult:
    """Evaluate the output-dynamics models open loop on ``WORKDIR/dataset.h5`` (with
    fit-sindy's model when ``composite.include_sindy``) and write ``WORKDIR/composite/``."""
    out = check_output_dir(Path(workdir))
    path = out / "dataset.h5"
    ds = read_dataset(path, made_by=options.hint("collect", study))
    cfg = study.config
    check_final_paths(out / "composite" / name for name in COMPOSITE_FILES)
    sindy = (load_sindy(out / "sindy", ds, made_by=options.hint("fit-sindy", study))
             if cfg.composite.include_sindy else None)
    t0 = time.monotonic()
    with progress("eval-composite", quiet=options.quiet) as update:
        evaluation = evaluate_composite(ds, cfg.composite, sindy=sindy, progress=update)
    result = EvalCompositeResult(evaluation, dataset_provenance(
        study, path, ds, wall_time_s=round(time.monotonic() - t0, 3)))
    result.write(out)
    for line in result.model_lines():
        log.info("%s", line)
    return result


__all__ = ["EvalCompositeOptions", "EvalCompositeResult", "run_eval_composite"]

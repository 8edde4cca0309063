"""The report stage (:mod:`dlonid.stages`): the work directory's artifacts in, one HTML page
(and one CSV per table beside it) out. It reads only what the stages wrote."""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path

from dlonid.config import Study
from dlonid.paths import check_final_paths, check_output_dir, safe_child
from dlonid.report.bench import bench_section, load_results
from dlonid.report.build import build_report, write_report
from dlonid.report.page import Report
from dlonid.stages import StageOptions

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class ReportOptions(StageOptions):
    """What ``dlonid report`` takes besides the study.

    Attributes
    ----------
    out : the page [default: ``reports/<study name>/index.html``]; the CSVs go beside it.
    gifs : animate the installation runs.
    bench : benchmark results folder (:mod:`dlonid.report.bench`); its results, if any, are
        a section of the page.
    """

    out: Path | None = None
    gifs: bool = True
    bench: Path | None = None

    def page(self, study: Study) -> Path:
        """The page to write."""
        return self.out or safe_child(Path("reports") / study.config.name, "index.html")


@dataclass
class ReportResult:
    """The computed page (:class:`dlonid.report.page.Report`) and where it goes."""

    report: Report
    out: Path
    written: list[Path] = field(default_factory=list)

    def write(self, workdir: Path) -> list[Path]:
        """Every table's CSV, then the page (``out``; it is not under ``workdir``)."""
        self.written = write_report(self.report, self.out)
        return self.written

    def summary(self) -> str:
        return f"wrote {self.out} and {len(self.written) - 1} CSV file(s) beside it"


def run_report(study: Study, workdir: Path, options: ReportOptions) -> ReportResult:
    """Build the page from ``workdir``'s artifacts (a stage that has not run gets a "not run
    yet" section) and write it."""
    cfg = study.config
    out = options.page(study)
    check_output_dir(out.parent, "folder of --out")
    check_final_paths([out])
    log.debug("report: building the page from %s", workdir)
    wd_arg = options.workdir_arg
    bench = load_results(options.bench) if options.bench is not None else []
    rep = build_report(Path(workdir), options.study_arg or cfg.name, cfg.description,
                       study.resolved(), study.path.parent,
                       workdir_option=str(wd_arg) if wd_arg else None, gifs=options.gifs,
                       title=cfg.name, bench=bench)
    result = ReportResult(rep, out)
    result.write(workdir)
    return result


def write_bench_page(results_dir: Path | str, out: Path | str) -> list[Path]:
    """The stand-alone benchmark page ``out`` (and its tables' CSVs) from every result in
    ``results_dir`` (:mod:`dlonid.report.bench`); returns the paths written."""
    results = load_results(results_dir)
    report = Report(study="bench", description=f"Benchmark results of {results_dir} "
                    f"({len(results)} benchmarks).", workdir=str(results_dir),
                    sections=[bench_section(results)], stages=[])
    return write_report(report, Path(out))


__all__ = ["ReportOptions", "ReportResult", "run_report", "write_bench_page"]

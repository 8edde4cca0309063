"""The benchmark page: every result in bench/results/ (whatever bench script wrote it, in the
format of docs/formats.md#bench) as one HTML page of ratios, with each benchmark's table.

    .venv/bin/python bench/page.py [--results bench/results] [--out reports/bench/index.html]

`make bench` runs the benchmarks and then this. `dlonid report` also adds the same section
to a study's report when bench/results/ holds results.
"""

from __future__ import annotations

import argparse

from dlonid.report.bench import load_results
from dlonid.report.stage import write_bench_page


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--results", default="bench/results")
    ap.add_argument("--out", default="reports/bench/index.html")
    args = ap.parse_args()
    n = len(load_results(args.results))
    write_bench_page(args.results, args.out)
    print(f"wrote {args.out} ({n} benchmark result(s) from {args.results})")


if __name__ == "__main__":
    main()

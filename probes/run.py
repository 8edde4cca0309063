"""Run dlonid's reliability probes (issue #17) and print a table and a summary.

    python probes/run.py [--group G] [-k SUBSTR] [--list] [--jobs 1] [--json out.json]

Exit 0 if every selected probe passes, 1 otherwise. Probes run in a fixed order, each in a
fresh sandbox, each bounded in time (a timeout is a failure). See probes/README.md.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
import traceback
from collections import Counter
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

if __package__ in (None, ""):
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from probes.cases import GROUPS, all_probes  # noqa: E402
from probes.harness import Probe, Result, Sandbox, Settings  # noqa: E402
from probes.refs import RefError, Refs  # noqa: E402


def parse(argv: list[str] | None) -> argparse.Namespace:
    """The command line."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--group", action="append", choices=GROUPS,
                    help="only this group (repeatable)")
    ap.add_argument("-k", dest="substr", action="append",
                    help="only probes whose id contains this (repeatable: any of them)")
    ap.add_argument("--list", action="store_true", help="list the probes and exit")
    ap.add_argument("--jobs", type=int, default=1, help="probes run at once (default 1; the "
                    "signal and concurrency probes are timing-sensitive)")
    ap.add_argument("--json", type=Path, help="also write the results here")
    ap.add_argument("--python", default=sys.executable, help="the interpreter that runs "
                    "`-m dlonid.cli` (default: this one)")
    ap.add_argument("--timeout", type=float, default=120.0, help="seconds per command")
    ap.add_argument("--tmp", type=Path, help="where sandboxes go (default: a new temp dir)")
    ap.add_argument("--ref-dir", type=Path, help="keep reference runs here and reuse them "
                    "while dlonid's code and the probe study are unchanged")
    ap.add_argument("--keep", action="store_true", help="keep every probe's sandbox")
    return ap.parse_args(argv)


def select(probes: list[Probe], groups: list[str] | None, substrs: list[str] | None
           ) -> list[Probe]:
    """The probes of the given groups whose id contains any of the substrings."""
    return [p for p in probes if (not groups or p.group in groups)
            and (not substrs or any(s in p.id for s in substrs))]


def run_one(probe: Probe, tmp: Path) -> tuple[Result, float]:
    """Run one probe in a fresh sandbox; an exception in the harness is a failure."""
    t0 = time.monotonic()
    sb = Sandbox(tmp / probe.id)
    try:
        res = probe.fn(sb)
    except RefError as exc:
        res = Result(False, str(exc))
    except Exception as exc:  # noqa: BLE001 - a broken probe must show, not stop the run
        tb = traceback.format_exc().strip().splitlines()[-1]
        res = Result(False, f"harness error: {type(exc).__name__}: {tb[:160]}")
    if res.ok:
        sb.cleanup()
    return res, time.monotonic() - t0


def table(rows: list[dict]) -> str:
    """The results as a fixed-width table."""
    w = max([len(r["id"]) for r in rows] + [2])
    g = max([len(r["group"]) for r in rows] + [5])
    lines = [f"{'id':<{w}}  {'group':<{g}}  {'':4}  reason"]
    for r in rows:
        lines.append(f"{r['id']:<{w}}  {r['group']:<{g}}  {'PASS' if r['ok'] else 'FAIL'}  "
                     f"{r['reason']} ({r['seconds']:.1f} s)")
    return "\n".join(lines)


def summary(rows: list[dict], seconds: float) -> str:
    """tried / passed / failed, per group and in total."""
    out = []
    tried, ok = Counter(r["group"] for r in rows), Counter(r["group"] for r in rows if r["ok"])
    for grp in GROUPS:
        if tried[grp]:
            out.append(f"  {grp:<12} tried {tried[grp]:3d}, passed {ok[grp]:3d}, "
                       f"failed {tried[grp] - ok[grp]:3d}")
    n, p = len(rows), sum(ok.values())
    out.append(f"tried {n}, passed {p}, failed {n - p} ({seconds:.0f} s)")
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    """Entry point: list or run the selected probes."""
    args = parse(argv)
    probes = select(all_probes(), args.group, args.substr)
    if args.list:
        for p in probes:
            print(f"{p.id}\t{p.group}\t{p.desc}")
        print(f"{len(probes)} probes")
        return 0
    Settings.python, Settings.timeout, Settings.keep = args.python, args.timeout, args.keep
    tmp = args.tmp or Path(tempfile.mkdtemp(prefix="dlonid-probes-"))
    tmp.mkdir(parents=True, exist_ok=True)
    Refs.root = args.ref_dir or tmp / "refs"
    t0 = time.monotonic()
    rows: list[dict] = []

    def one(p: Probe) -> dict:
        res, secs = run_one(p, tmp / "probes")
        row = {"id": p.id, "group": p.group, "ok": res.ok, "reason": res.reason,
               "seconds": round(secs, 2), "desc": p.desc}
        print(f"{'PASS' if res.ok else 'FAIL'}  {p.id}: {res.reason}", flush=True)
        return row
    heavy = [p for p in probes if p.heavy]
    light = [p for p in probes if not p.heavy]
    with ThreadPoolExecutor(max(1, args.jobs)) as pool:
        rows += list(pool.map(one, light))
    rows += [one(p) for p in heavy]  # timing-sensitive: always one at a time
    order = {p.id: i for i, p in enumerate(probes)}
    rows.sort(key=lambda r: order[r["id"]])
    seconds = time.monotonic() - t0
    print()
    print(table(rows))
    print()
    print(summary(rows, seconds))
    print(f"sandboxes of failing probes: {tmp / 'probes'}")
    if args.json:
        args.json.write_text(json.dumps({"seconds": round(seconds, 1), "results": rows},
                                        indent=2) + "\n")
    return 0 if all(r["ok"] for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())

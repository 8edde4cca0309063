"""Logs: ``dlonid import`` of hostile log files and paths, ``dlonid export`` to hostile paths
(docs/log-format.md). A bad log is exit 2 naming the file, the row or the column, and leaves
no dataset behind; export writes only the LOG it is given."""

from __future__ import annotations

import os
from collections.abc import Callable

from probes.checks import cli, failed
from probes.harness import Probe, Sandbox
from probes.refs import seed

HEADER = "trajectory,t,x0,y0,theta0,x1,y1,theta1,held,static\n"


def _rows(n: int = 5, scale: float = 1.0, t_step: float = 0.1) -> str:
    return "".join(f"0,{i * t_step:g},{0.1 * scale},0,0,{0.3 * scale},0,0,0,\n"
                   for i in range(n))


def _log(name: str, text: str | bytes) -> Callable[[Sandbox], None]:
    return lambda sb: (sb.write(name, text), None)[1]


def _import(log: str, *more: str) -> list[str]:
    return ["import", log, "--study", "probe", "--workdir", "work", *more]


def _no_dataset(sb: Sandbox, proc: object) -> None | object:
    return failed("a dataset.h5 was written") if (sb.work / "dataset.h5").exists() else None


def _fifo(sb: Sandbox) -> None:
    os.mkfifo(sb.path("fifo.csv"))


def _exported(sb: Sandbox) -> None:
    seed(sb, "collect")
    os.replace(sb.work / "dataset.h5", sb.path("ref.h5"))


BAD_LOGS = [  # (id, file name, content, what the message must name)
    ("empty", "e.csv", "", "empty"),
    ("header-only", "h.csv", HEADER, "empty"),
    ("binary", "b.csv", bytes(range(256)) * 8, "b.csv"),
    ("latin1", "l.csv", HEADER.encode() + "0,0,caf\xe9,0,0,0,0,0,0,\n".encode("latin-1"),
     "l.csv"),
    ("csv-as-parquet", "c.parquet", HEADER + _rows(), "c.parquet"),
    ("missing-column", "m.csv", HEADER.replace(",theta1", "") + "0,0,0,0,0,0,0,0,\n",
     "theta1"),
    ("mm", "mm.csv", HEADER + _rows(scale=1000), "millimetres"),
    ("time-backwards", "tb.csv", HEADER + _rows(t_step=-0.1), "row 2"),
    ("held-unknown", "hu.csv", HEADER + _rows().replace(",0,\n", ",9,\n"), "held"),
    ("static-is-held", "sh.csv", HEADER + _rows().replace(",0,\n", ",0,0\n"),
     "both held and static"),
    ("nan-time", "nt.csv", HEADER + "0,nan,0,0,0,0,0,0,0,\n" + _rows(), "'t'"),
    ("too-short", "ts.csv", HEADER + _rows(), "no segment"),
    ("quote-bomb", "q.csv", HEADER + '"' * 5000 + "\n", "q.csv"),
    # a file cut inside its last row: named plainly, not as numpy's np.float64(nan)
    ("truncated-row", "tr.csv", HEADER + _rows() + "0,0.5,0.1,0", "a missing value"),
    ("inf-pose", "inf.csv", HEADER + _rows().replace("0.3,", "inf,", 1), "'x1': inf"),
    ("truncated-parquet", "tp.parquet", b"PAR1" + bytes(100), "tp.parquet"),
]


def probes() -> list[Probe]:
    """The logs group."""
    out = [cli(f"logs-import-{pid}", "logs", f"import of a log that is {pid}: exit 2 naming "
               f"{mention}, no dataset", _import(name), 2, mention=[mention],
               setup=_log(name, text), extra=_no_dataset)
           for pid, name, text, mention in BAD_LOGS]
    out += [
        cli("logs-import-fifo", "logs", "import of a FIFO: exit 2, no hang", _import(
            "fifo.csv"), 2, mention=["fifo.csv"], setup=_fifo, extra=_no_dataset),
        cli("logs-import-folder", "logs", "import of a folder: exit 2", _import("work"), 2),
        cli("logs-import-suffix", "logs", "import of a .txt log: exit 2 naming the suffix",
            _import("log.txt"), 2, mention=[".csv"], setup=_log("log.txt", HEADER + _rows())),
        cli("logs-import-format-unknown-key", "logs", "a --format file with an unknown key: "
            "exit 2 naming it", _import("g.csv", "--format", "f.yaml"), 2,
            mention=["colums"], setup=lambda sb: (sb.write("g.csv", HEADER + _rows()),
                                                  sb.write("f.yaml", "colums: 3\n"), None)[2]),
        cli("logs-import-workdir-under-file", "logs", "import into a work dir under a file: "
            "exit 2", ["import", "g.csv", "--study", "probe", "--workdir", "g.csv/w"], 2,
            setup=_log("g.csv", HEADER + _rows())),
        cli("logs-import-over-collect", "logs", "import into a work dir holding a simulated "
            "dataset: exit 2 naming --force, the dataset unchanged", _import("g.csv"), 2,
            mention=["--force"], setup=lambda sb: (seed(sb, "collect"), sb.write(
                "g.csv", HEADER + _rows(400)), None)[2]),
        cli("logs-export-under-file", "logs", "export to a path under a file: exit 2",
            ["export", "ref.h5", "ref.h5/x.csv"], 2, setup=_exported),
        cli("logs-export-proc", "logs", "export into /proc: exit 2",
            ["export", "ref.h5", "/proc/x.csv"], 2, setup=_exported),
        cli("logs-export-folder", "logs", "export onto an existing folder: exit 2",
            ["export", "ref.h5", "d.csv"], 2, setup=lambda sb: (_exported(sb), os.mkdir(
                sb.path("d.csv")), None)[2]),
        cli("logs-export-suffix", "logs", "export to a .txt: exit 2 naming the suffix",
            ["export", "ref.h5", "x.txt"], 2, mention=[".parquet"], setup=_exported),
        cli("logs-export-not-dataset", "logs", "export of a text file: exit 2",
            ["export", "g.csv", "x.csv"], 2, setup=_log("g.csv", HEADER)),
        cli("logs-round-trip", "logs", "export of the reference dataset, then import: exit 0",
            ["export", "ref.h5", "work/ref.parquet"], 0, setup=_exported,
            extra=lambda sb, p: None if sb.run(*_import("work/ref.parquet")).rc == 0
            else failed("import of the exported reference failed")),
    ]
    return out

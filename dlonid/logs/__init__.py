"""Measured data in and out: the tabular log format (docs/log-format.md), ``dlonid import``
(a log -> a schema-v1 dataset without the state) and ``dlonid export`` (any dataset -> a log)."""

from dlonid.logs.export import log_frame, write_log
from dlonid.logs.format import LogFormat, LogTrajectory, read_log
from dlonid.logs.importing import ImportResult, file_sha256, import_log, run_import
from dlonid.logs.resample import Counts

__all__ = ["Counts", "ImportResult", "LogFormat", "LogTrajectory", "file_sha256", "import_log",
           "log_frame", "read_log", "run_import", "write_log"]

"""The ``dlonid`` command line (``dlonid.cli:main``, ``python -m dlonid.cli``).

Exit codes: 0 success, 1 a failure while running, 2 bad usage or bad input, 130 interrupted
(SIGINT, Ctrl-C), 143 terminated (SIGTERM); an interrupted stage resumes when re-run.
"""

from __future__ import annotations

from dlonid.cli import logs, robustness, stages, suite  # noqa: F401  (register their commands on the group)
from dlonid.cli.app import cli, main

__all__ = ["cli", "main"]

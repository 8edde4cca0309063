"""The small error hierarchy of dlonid; the CLI maps it to exit codes.

``InputError`` and its subclasses are the user's to fix (exit code 2); ``RunError`` and its
subclasses are failures while running (exit code 1). Every message says what went wrong, where,
and what to do about it, so the CLI can print it alone without a traceback.
"""

from __future__ import annotations


class DlonidError(Exception):
    """Base of every error dlonid raises on purpose."""

    exit_code = 1


class InputError(DlonidError):
    """Bad usage or bad input: a config, a file or an option the user can fix (exit 2)."""

    exit_code = 2


class ConfigError(InputError):
    """A config file that is missing, unparsable, or has an unknown key or impossible value."""


class DataError(InputError):
    """A data file that is missing, truncated, corrupt, or of another schema version."""


class MissingArtifactError(DataError):
    """An upstream artifact that has not been made yet; the message names the command."""


class RunError(DlonidError):
    """A failure while running (exit 1)."""


class SimulationError(RunError):
    """The physics simulation could not go on."""


class DivergenceError(SimulationError):
    """The simulation produced non-finite values, capped joint speeds or links flying apart."""


def command_hint(stage: str, study: str, workdir: object = None) -> str:
    """The command line that (re)makes a stage's outputs, for "make it with ..." messages:
    ``dlonid STAGE --study STUDY [--workdir WORKDIR]`` (shell-quoted), with the ``--workdir``
    that was given so the command writes where the reader looks."""
    import shlex

    line = f"dlonid {stage} --study {shlex.quote(str(study))}"
    return line + (f" --workdir {shlex.quote(str(workdir))}" if workdir is not None else "")

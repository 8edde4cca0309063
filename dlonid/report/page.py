"""The report page's building blocks (figures, text, sections, the report itself) and the
command hint that the sections show for a stage not run yet. Shared by :mod:`report.build`
and :mod:`report.install`, which both build sections, so neither has to import the other."""

from __future__ import annotations

import base64
from dataclasses import dataclass, field
from typing import Any

from dlonid import __version__
from dlonid.errors import command_hint
from dlonid.report import cells as C


@dataclass(frozen=True)
class Figure:
    id: str
    caption: str
    mime: str
    data: bytes
    alt: str = ""

    @property
    def src(self) -> str:
        return f"data:{self.mime};base64,{base64.b64encode(self.data).decode('ascii')}"


@dataclass
class Section:
    """One part of the page; ``commands`` set means stages it needs have not run yet (the
    commands that make them, in order)."""

    id: str
    title: str
    commands: list[str] = field(default_factory=list)
    intro: list[str] = field(default_factory=list)
    blocks: list[Any] = field(default_factory=list)   # Table, Figure or Text, in page order
    notes: list[str] = field(default_factory=list)


@dataclass(frozen=True)
class Text:
    text: str
    pre: bool = False
    title: str = ""


@dataclass
class Report:
    study: str
    description: str
    workdir: str
    sections: list[Section]
    stages: list[dict[str, str]]
    version: str = __version__

    @property
    def tables(self) -> list[C.Table]:
        return [b for s in self.sections for b in s.blocks if isinstance(b, C.Table)]


def stage_command(stage: str, study: str, workdir: str | None) -> str:
    """The command that makes ``stage``'s output for ``study`` (with ``--workdir`` when one was
    given)."""
    return command_hint(stage, study, workdir or None)



def stage_section(id: str, title: str, ready: bool, stages: list[str], study: str,
                  wd: str | None) -> Section:
    """A section of the page; when what it shows is not ``ready``, it lists the commands of
    ``stages`` that make it (``Section.commands`` set: the caller returns it as it is)."""
    sec = Section(id, title)
    if not ready:
        sec.commands = [stage_command(s, study, wd) for s in stages]
    return sec


__all__ = ["Figure", "Report", "Section", "Text", "stage_command", "stage_section"]

"""The report's table model and cell formatting: :class:`Cell`, :class:`Column`,
:class:`Table` (its HTML header rows and its CSV as a DataFrame), and the number formats the
tables share (the paper's a × 10^b as ``sci``, ``fixed``, ``integer``, ``general``). Used by the
paper's tables (:mod:`dlonid.report.tables`), the SINDy tables
(:mod:`dlonid.report.sindy_tables`) and the provenance table (:mod:`dlonid.report.build`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from dlonid.atomic import frame_csv

if TYPE_CHECKING:
    import pandas as pd

NA = "N/A"
MISSING = "—"
NOT_RUN = "not run yet"


# ----------------------------------------------------------------------------- table model
@dataclass(frozen=True)
class Cell:
    """One cell: its text, the value written to CSV (None: the text), CSS classes, tooltip."""

    text: str
    value: Any = None
    cls: str = ""
    title: str = ""


@dataclass(frozen=True)
class Column:
    label: str
    key: str          # CSV column name
    group: str = ""   # top header spanning consecutive columns with the same group
    csv_only: bool = False  # full-precision columns of the CSV, not shown in the page


@dataclass(frozen=True)
class Table:
    id: str
    caption: str
    columns: list[Column]
    rows: list[list[Cell]]
    notes: list[str] = field(default_factory=list)

    @property
    def shown(self) -> list[Column]:
        return [c for c in self.columns if not c.csv_only]

    @property
    def html_rows(self) -> list[list[Cell]]:
        """Rows without the CSV-only cells."""
        keep = [i for i, c in enumerate(self.columns) if not c.csv_only]
        return [[row[i] for i in keep] for row in self.rows]

    def header_rows(self) -> list[list[tuple[str, int, int, str]]]:
        """HTML header rows as (label, colspan, rowspan, class) cells."""
        cols = self.shown
        if not any(c.group for c in cols):
            return [[(c.label, 1, 1, "") for c in cols]]
        top: list[tuple[str, int, int, str]] = []
        sub: list[tuple[str, int, int, str]] = []
        i = 0
        while i < len(cols):
            c = cols[i]
            if not c.group:
                top.append((c.label, 1, 2, ""))
                i += 1
                continue
            j = i
            while j < len(cols) and cols[j].group == c.group:
                sub.append((cols[j].label, 1, 1, "sub"))
                j += 1
            top.append((c.group, j - i, 1, "group"))
            i = j
        return [top, sub]

    def frame(self) -> pd.DataFrame:
        """The table as a DataFrame: a column per :class:`Column` (named by its key, CSV-only
        columns included), each cell's value (its text where it has none; booleans as
        ``true``/``false``)."""
        import pandas as pd

        return pd.DataFrame([[_csv_value(c) for c in row] for row in self.rows],
                            columns=[c.key for c in self.columns], dtype=object)

    def csv_text(self) -> str:
        """The CSV of :meth:`frame` (:func:`dlonid.atomic.frame_csv`)."""
        return frame_csv(self.frame())


def _csv_value(c: Cell) -> Any:
    v = c.text if c.value is None else c.value
    return str(v).lower() if isinstance(v, bool) else v


# ----------------------------------------------------------------------------- formatting
def finite_number(v: Any) -> float | None:
    """``v`` as a finite float, or None (missing, a bool, not a number, NaN or infinite)."""
    if isinstance(v, bool) or v is None:
        return None
    try:
        f = float(v)
    except (TypeError, ValueError):
        return None
    return f if math.isfinite(f) else None


def sci(v: Any, digits: int = 2) -> str:
    """1.50e-3 style (the paper's a × 10^b), or — when missing."""
    f = finite_number(v)
    if f is None:
        return MISSING
    if f == 0:
        return "0"
    e = int(math.floor(math.log10(abs(f))))
    m = f / 10 ** e
    if round(abs(m), digits) >= 10:
        m, e = m / 10, e + 1
    return f"{m:.{digits}f}e{e}"


def fixed(v: Any, digits: int = 3) -> str:
    f = finite_number(v)
    return MISSING if f is None else f"{f:.{digits}f}"


def integer(v: Any) -> str:
    f = finite_number(v)
    return MISSING if f is None else str(int(round(f)))


def general(v: Any, digits: int = 3) -> str:
    f = finite_number(v)
    return MISSING if f is None else f"{f:.{digits}g}"


def cell(v: Any, fmt: Callable[[Any], str] = sci, cls: str = "",
         title: str = "") -> Cell:
    f = finite_number(v)
    if f is not None and fmt is integer:
        f = int(round(f))
    return Cell(fmt(v), value=f if f is not None else "", cls=cls, title=title)


def text(s: str, cls: str = "", title: str = "") -> Cell:
    return Cell(s, cls=cls, title=title)


def paper_cell(v: Any, fmt: Callable[[Any], str] = sci) -> Cell:
    if v is None:
        return Cell(NA, value="", cls="paper")
    return Cell(fmt(v), value=v, cls="paper")


__all__ = ["MISSING", "NA", "NOT_RUN", "Cell", "Column", "Table", "cell", "finite_number",
           "fixed", "general", "integer", "paper_cell", "sci", "text"]

"""The report as data: a document of sections holding paragraphs, lists, tables and figures.

:mod:`slabtrack.report.content` builds a :class:`Document` from a study; the templates of
:mod:`slabtrack.report.render` turn the same document into HTML and Markdown, so the two
formats cannot drift apart. Every block has a ``kind`` that the templates dispatch on.

Adding a paragraph is appending a :class:`Paragraph` to a section's ``blocks``; adding a
column is one more entry in the :class:`Column` list a table is built from
(:meth:`Table.from_records`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

__all__ = ["Document", "Section", "Paragraph", "BulletList", "Table", "Column", "Figure",
           "Preformatted", "Callout", "fmt_num", "fmt_pct"]


def fmt_num(x, fmt: str = "{:.4g}") -> str:
    """A number as text: ``"n/a"`` for NaN, ``"inf"``/``"-inf"``, else ``fmt``."""
    try:
        xf = float(x)
    except (TypeError, ValueError):
        return str(x)
    if math.isnan(xf):
        return "n/a"
    if math.isinf(xf):
        return "inf" if xf > 0 else "-inf"
    return fmt.format(xf)


def fmt_pct(x) -> str:
    """A fraction as a signed percentage (``0.15`` -> ``"+15.0 %"``), ``"n/a"`` if not finite."""
    if x is None:
        return "n/a"
    try:
        xf = float(x)
    except (TypeError, ValueError):
        return "n/a"
    return fmt_num(100.0 * xf, "{:+.1f} %") if math.isfinite(xf) else "n/a"


@dataclass
class Paragraph:
    """Running text. ``strong`` renders it bold; ``css`` is an HTML class (``"small"``)."""

    text: str
    strong: bool = False
    css: str = ""
    kind: str = field(default="paragraph", init=False)


@dataclass
class BulletList:
    """A list of ``(label, text)`` items; an empty label gives a plain item."""

    items: list[tuple[str, str]]
    kind: str = field(default="bullets", init=False)


@dataclass
class Column:
    """One column of a table built from records.

    Attributes
    ----------
    header : str
        Column heading as shown.
    value : callable
        ``record -> str``: the cell text.
    verdict : bool
        The cell is a verdict ("reproduced", ...): HTML colours it by its text.
    """

    header: str
    value: Callable[[dict], str]
    verdict: bool = False


@dataclass
class Table:
    """A table: ``head`` (n_columns strings) and ``rows`` (lists of n_columns strings).

    ``id`` is the HTML element id (a stable hook for tests and readers), ``verdict_columns``
    the indices of verdict cells, ``wide`` puts it in a horizontally scrolling box.
    """

    id: str
    head: list[str]
    rows: list[list[str]]
    caption: str = ""
    verdict_columns: tuple[int, ...] = ()
    wide: bool = False
    nowrap: bool = False
    kind: str = field(default="table", init=False)

    @classmethod
    def from_records(cls, id: str, records: Sequence[dict], columns: Sequence[Column],
                     **kw) -> "Table":
        """A table with one row per record and one column per :class:`Column`."""
        head = [c.header for c in columns]
        rows = [[str(c.value(r)) for c in columns] for r in records]
        verdicts = tuple(j for j, c in enumerate(columns) if c.verdict)
        return cls(id=id, head=head, rows=rows, verdict_columns=verdicts, **kw)

    def column(self, header: str) -> list[str]:
        """The cells of the column headed ``header``."""
        j = self.head.index(header)
        return [r[j] for r in self.rows]


@dataclass
class Figure:
    """A figure: ``src`` is a ``data:image/png;base64,...`` URI (HTML) or a relative path."""

    key: str
    title: str
    src: str
    kind: str = field(default="figure", init=False)


@dataclass
class Preformatted:
    """Verbatim text (the study definition); ``lang`` labels a Markdown code fence."""

    id: str
    text: str
    lang: str = ""
    kind: str = field(default="pre", init=False)


@dataclass
class Callout:
    """A highlighted box (the incomplete-study warning) with a bold lead text and blocks."""

    id: str
    text: str
    blocks: list = field(default_factory=list)
    kind: str = field(default="callout", init=False)


@dataclass
class Section:
    """A titled section; ``id`` is the HTML id of its heading."""

    id: str
    title: str
    blocks: list = field(default_factory=list)

    def add(self, block) -> "Section":
        self.blocks.append(block)
        return self


@dataclass
class Document:
    """The whole report: title, lead blocks (before the first section) and sections."""

    title: str
    lead: list = field(default_factory=list)
    sections: list[Section] = field(default_factory=list)

    def section(self, id: str) -> Section:
        """The section with HTML id ``id``."""
        for s in self.sections:
            if s.id == id:
                return s
        raise KeyError(id)

    def tables(self) -> dict[str, Table]:
        """Every table of the document by id (also those inside callouts)."""
        out = {}

        def walk(blocks):
            for b in blocks:
                if isinstance(b, Table):
                    out[b.id] = b
                elif isinstance(b, Callout):
                    walk(b.blocks)

        walk(self.lead)
        for s in self.sections:
            walk(s.blocks)
        return out

    def figures(self) -> list[Figure]:
        return [b for s in self.sections for b in s.blocks if isinstance(b, Figure)]

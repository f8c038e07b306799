"""The reports' layout kit (reportlab's platypus): the A4 page with its header and
footer, paragraph styles, tables laid out from their content whose cells wrap at word
boundaries, label-value facts, charts as images, and the document built from a story.

The text is set in DejaVu Sans (shipped with matplotlib, the same face as the charts),
which covers every character a name or a message may hold; reportlab's built-in fonts
cover Latin-1 only. Nothing here reads a record: the reports (:mod:`backend.reports.pdf`)
decide what goes on the page.
"""

from __future__ import annotations

import io
import math
import threading
from collections.abc import Sequence
from datetime import UTC, datetime, tzinfo
from pathlib import Path
from typing import Any
from xml.sax.saxutils import escape

import matplotlib
from reportlab.lib import colors  # type: ignore[import-untyped]
from reportlab.lib.enums import TA_LEFT, TA_RIGHT  # type: ignore[import-untyped]
from reportlab.lib.pagesizes import A4  # type: ignore[import-untyped]
from reportlab.lib.styles import ParagraphStyle  # type: ignore[import-untyped]
from reportlab.lib.units import mm  # type: ignore[import-untyped]
from reportlab.lib.utils import ImageReader  # type: ignore[import-untyped]
from reportlab.pdfbase import pdfmetrics  # type: ignore[import-untyped]
from reportlab.pdfbase.ttfonts import TTFont  # type: ignore[import-untyped]
from reportlab.platypus import (  # type: ignore[import-untyped]
    Image,
    Paragraph,
    SimpleDocTemplate,
    Table,
    TableStyle,
)

FONT = "DejaVuSans"
BOLD = "DejaVuSans-Bold"
_FACES = {
    FONT: "DejaVuSans",
    BOLD: "DejaVuSans-Bold",
    "DejaVuSans-Oblique": "DejaVuSans-Oblique",
    "DejaVuSans-BoldOblique": "DejaVuSans-BoldOblique",
}
_fonts_lock = threading.Lock()
_fonts_ready = False

PAGE_W, PAGE_H = A4
MARGIN = 16 * mm
FRAME_W = PAGE_W - 2 * MARGIN
NOT_A_DEVICE = "Research and clinical-trial software, not a certified medical device."


def register_fonts() -> None:
    """Register DejaVu Sans with reportlab, once per process (before any text is measured)."""
    global _fonts_ready  # noqa: PLW0603 - once per process, under the lock
    with _fonts_lock:
        if _fonts_ready:
            return
        ttf = Path(matplotlib.get_data_path()) / "fonts" / "ttf"
        for name, file in _FACES.items():
            pdfmetrics.registerFont(TTFont(name, str(ttf / f"{file}.ttf")))
        pdfmetrics.registerFontFamily(
            FONT,
            normal=FONT,
            bold=BOLD,
            italic="DejaVuSans-Oblique",
            boldItalic="DejaVuSans-BoldOblique",
        )
        _fonts_ready = True


_STYLES: dict[str, Any] = {
    "title": ParagraphStyle("title", fontName=BOLD, fontSize=16, leading=20, spaceAfter=2),
    "subtitle": ParagraphStyle(
        "subtitle",
        fontName=FONT,
        fontSize=10,
        leading=13,
        textColor=colors.HexColor("#333333"),
        spaceAfter=8,
    ),
    "h2": ParagraphStyle(
        "h2", fontName=BOLD, fontSize=11.5, leading=14, spaceBefore=10, spaceAfter=4
    ),
    "body": ParagraphStyle(
        "body", fontName=FONT, fontSize=9.5, leading=12.5, alignment=TA_LEFT, spaceAfter=4
    ),
    "note": ParagraphStyle(
        "note",
        fontName=FONT,
        fontSize=7.5,
        leading=9.5,
        textColor=colors.HexColor("#444444"),
        spaceAfter=4,
    ),
    "cell": ParagraphStyle("cell", fontName=FONT, fontSize=8, leading=9.5),
    "head": ParagraphStyle("head", fontName=BOLD, fontSize=8, leading=9.5),
    "head_right": ParagraphStyle(
        "head_right", fontName=BOLD, fontSize=8, leading=9.5, alignment=TA_RIGHT
    ),
    "cell_right": ParagraphStyle(
        "cell_right", fontName=FONT, fontSize=8, leading=9.5, alignment=TA_RIGHT
    ),
}


def para(text: str, style: str = "body") -> Paragraph:
    """A paragraph of markup ``text`` in one of the kit's styles (``title``, ``h2``, ``body``,
    ``note``, ``cell``...)."""
    return Paragraph(text, _STYLES[style])


def escaped(value: object) -> str:
    """User or database text, safe inside a paragraph's markup."""
    return escape(str(value))


def local_time(at: datetime | None, tz: tzinfo, fmt: str = "%d %b %Y %H:%M") -> str:
    """``at`` in ``tz``, formatted; an en dash when unknown."""
    return "–" if at is None else at.astimezone(tz).strftime(fmt)


def tz_name(tz: tzinfo) -> str:
    """The time zone's name as the reports print it."""
    return str(tz)


def image(png: bytes, width: float = FRAME_W) -> Image:
    """A PNG (a chart) ``width`` wide, pt, its height from its aspect ratio."""
    w_px, h_px = ImageReader(io.BytesIO(png)).getSize()
    return Image(io.BytesIO(png), width=width, height=width * h_px / w_px)


_GRID = [
    ("FONT", (0, 0), (-1, -1), FONT, 8),
    ("FONT", (0, 0), (-1, 0), BOLD, 8),
    ("LINEBELOW", (0, 0), (-1, 0), 0.8, colors.black),
    ("LINEBELOW", (0, 1), (-1, -1), 0.25, colors.HexColor("#999999")),
    ("VALIGN", (0, 0), (-1, -1), "TOP"),
    ("TOPPADDING", (0, 0), (-1, -1), 2),
    ("BOTTOMPADDING", (0, 0), (-1, -1), 2),
    ("LEFTPADDING", (0, 0), (-1, -1), 3),
    ("RIGHTPADDING", (0, 0), (-1, -1), 3),
]


CELL_PAD = 6.0 + 0.5
"""A cell's left plus right padding (``_GRID``: 3 pt each side), pt, and half a point
for rounding: a word exactly as wide as its column would still be split."""


def _words_width(text: str, font: str, size: float) -> tuple[float, float]:
    """The width of ``text``'s widest word and of the whole text on one line, pt."""
    widest = max((pdfmetrics.stringWidth(w, font, size) for w in text.split()), default=0.0)
    return widest, pdfmetrics.stringWidth(text, font, size)


def column_widths(rows: Sequence[Sequence[str]], frame_w: float = FRAME_W) -> list[float]:
    """Column widths from the content: each column at least its widest word (header in
    bold), so no word breaks and no text runs into the next column; the room left is
    shared in proportion to how much more each column would need to fit on one line.
    The table never exceeds ``frame_w``, and fills it only when its text needs it."""
    n = len(rows[0])
    least = [0.0] * n
    whole = [0.0] * n
    for k, row in enumerate(rows):
        font = BOLD if k == 0 else FONT
        for i, text in enumerate(row):
            word, line = _words_width(text, font, 8)
            least[i] = max(least[i], word + CELL_PAD)
            whole[i] = max(whole[i], line + CELL_PAD)
    if sum(whole) <= frame_w:
        return whole
    spare = frame_w - sum(least)
    if spare <= 0:  # more columns than the page holds: shrink them all alike
        return [w * frame_w / sum(least) for w in least]
    need = [w - m for w, m in zip(whole, least, strict=True)]
    return [m + spare * d / sum(need) for m, d in zip(least, need, strict=True)]


def data_table(rows: Sequence[Sequence[str]], numeric_from: int = 1) -> Table:
    """A table with a bold header row, repeated on each page, laid out from its content
    (:func:`column_widths`); every cell wraps at word boundaries; columns from
    ``numeric_from`` right-aligned."""
    widths = column_widths(rows)

    def cell(text: str, k: int, i: int) -> Paragraph:
        style = ("head" if k == 0 else "cell") + ("_right" if i >= numeric_from else "")
        return para(escaped(text), style)

    cells = [[cell(text, k, i) for i, text in enumerate(row)] for k, row in enumerate(rows)]
    table = Table(cells, colWidths=widths, repeatRows=1, hAlign="LEFT")
    table.setStyle(TableStyle([*_GRID, ("VALIGN", (0, 0), (-1, 0), "BOTTOM")]))
    return table


def facts_table(pairs: Sequence[tuple[str, str]], columns: int = 2) -> Table:
    """Label-value pairs in ``columns`` side-by-side columns."""
    cells: list[list[object]] = []
    per_row = [pairs[i : i + columns] for i in range(0, len(pairs), columns)]
    for chunk in per_row:
        row: list[object] = []
        for label, value in chunk:
            row += [para(f"<b>{escaped(label)}</b>", "cell"), para(escaped(value), "cell")]
        row += [""] * (2 * columns - len(row))
        cells.append(row)
    label_w, value_w = 30 * mm, FRAME_W / columns - 30 * mm
    table = Table(cells, colWidths=[label_w, value_w] * columns, hAlign="LEFT")
    table.setStyle(
        TableStyle(
            [
                ("VALIGN", (0, 0), (-1, -1), "TOP"),
                ("TOPPADDING", (0, 0), (-1, -1), 1.5),
                ("BOTTOMPADDING", (0, 0), (-1, -1), 1.5),
                ("LINEBELOW", (0, 0), (-1, -1), 0.25, colors.HexColor("#cccccc")),
            ]
        )
    )
    return table


def degrees_cell(rad: float | None, decimals: int = 2) -> str:
    """Degrees as a bare number for a table whose header carries the unit."""
    if rad is None or not math.isfinite(rad):
        return "–"
    return f"{math.degrees(rad):.{decimals}f}"


class _Pages:
    """Header and footer of every page."""

    def __init__(self, title: str, patient_code: str, generated: str) -> None:
        self.title = title
        self.patient_code = patient_code
        self.generated = generated

    def __call__(self, canvas: Any, doc: Any) -> None:
        canvas.saveState()
        canvas.setFont(FONT, 7.5)
        canvas.setFillColor(colors.HexColor("#333333"))
        top = PAGE_H - MARGIN + 6 * mm
        canvas.drawString(MARGIN, top, f"pamdash · {self.title} · {self.patient_code}")
        canvas.drawRightString(PAGE_W - MARGIN, top, f"generated {self.generated}")
        canvas.setLineWidth(0.4)
        canvas.line(MARGIN, top - 2, PAGE_W - MARGIN, top - 2)
        canvas.drawString(MARGIN, MARGIN - 8 * mm, f"{NOT_A_DEVICE} Angles in degrees.")
        canvas.drawRightString(PAGE_W - MARGIN, MARGIN - 8 * mm, f"page {doc.page}")
        canvas.restoreState()


def build_pdf(story: list[Any], title: str, patient_code: str, tz: tzinfo) -> bytes:
    """The PDF of ``story`` on A4, every page headed with ``title``, ``patient_code`` and when
    it was generated (in ``tz``), and footed with the page number."""
    register_fonts()
    buf = io.BytesIO()
    generated = datetime.now(UTC).astimezone(tz).strftime("%d %b %Y %H:%M ") + tz_name(tz)
    doc = SimpleDocTemplate(
        buf,
        pagesize=A4,
        leftMargin=MARGIN,
        rightMargin=MARGIN,
        topMargin=MARGIN,
        bottomMargin=MARGIN,
        title=f"pamdash {title} {patient_code}",
        author="pamdash",
        subject=title,
        creator="pamdash",
    )
    pages = _Pages(title, patient_code, generated)
    doc.build(story, onFirstPage=pages, onLaterPages=pages)
    return buf.getvalue()

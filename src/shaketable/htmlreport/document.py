"""The HTML page both reports are built with: :class:`HtmlDocument`, self-contained and sortable.

One file, readable offline: the figures are PNG images embedded as
``data:`` URLs, the style sheet and a small script are inline, and nothing
is fetched from the network. Every table is sortable: a click on a column
header sorts the rows by that column (numbers as numbers, by the raw value
each cell carries in ``data-sort``; text case-insensitively; missing values
last), a second click reverses the order. Nothing here draws: the PNG images
come from :mod:`shaketable.figures`.
"""

from __future__ import annotations

import base64
import html
import math
import numbers
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..output import write_text

_CSS = """
body { font-family: system-ui, sans-serif; margin: 2em auto; max-width: 1200px; padding: 0 1em; color: #222; }
h1 { font-size: 1.6em; } h2 { font-size: 1.3em; margin-top: 2em; } h3 { font-size: 1.1em; }
.scroll { overflow-x: auto; margin: 1em 0; }
table.sortable { border-collapse: collapse; font-size: 0.85em; }
table.sortable caption { caption-side: top; text-align: left; font-weight: bold; padding: 0.3em 0; }
table.sortable th, table.sortable td { border: 1px solid #ccc; padding: 0.25em 0.5em; text-align: right; }
table.sortable td:not([data-sort]), table.sortable th:first-child { text-align: left; }
table.sortable th { background: #eee; cursor: pointer; user-select: none; position: sticky; top: 0; }
table.sortable th[aria-sort="ascending"]::after { content: " \\25B2"; }
table.sortable th[aria-sort="descending"]::after { content: " \\25BC"; }
table.sortable tbody tr:nth-child(even) { background: #f7f7f7; }
figure { margin: 1.5em 0; } figure img { max-width: 100%; height: auto; border: 1px solid #ddd; }
figcaption { font-size: 0.9em; color: #444; margin-top: 0.3em; }
"""

# Sorting: numbers by value, text case-insensitively, empty cells last whatever the direction.
_JS = """
(function () {
  "use strict";
  function key(cell) {
    var raw = cell.hasAttribute("data-sort") ? cell.getAttribute("data-sort") : cell.textContent;
    raw = raw.trim();
    if (raw === "") { return {kind: 2, value: 0}; }
    var n = Number(raw);
    return isNaN(n) ? {kind: 1, value: raw.toLowerCase()} : {kind: 0, value: n};
  }
  function compare(a, b) {
    if (a.kind !== b.kind) { return a.kind - b.kind; }
    return a.value < b.value ? -1 : (a.value > b.value ? 1 : 0);
  }
  function sortBy(table, column, th) {
    var body = table.tBodies[0];
    var descending = th.getAttribute("aria-sort") === "ascending";
    var rows = Array.prototype.slice.call(body.rows).map(function (row, i) {
      return {row: row, key: key(row.cells[column]), index: i};
    });
    rows.sort(function (a, b) {
      var c = compare(a.key, b.key);
      if (descending && a.key.kind === b.key.kind) { c = -c; }
      return c !== 0 ? c : a.index - b.index;
    });
    rows.forEach(function (r) { body.appendChild(r.row); });
    Array.prototype.forEach.call(table.tHead.rows[0].cells, function (h) { h.removeAttribute("aria-sort"); });
    th.setAttribute("aria-sort", descending ? "descending" : "ascending");
  }
  document.querySelectorAll("table.sortable").forEach(function (table) {
    Array.prototype.forEach.call(table.tHead.rows[0].cells, function (th, column) {
      th.tabIndex = 0;
      th.title = "sort by this column";
      th.addEventListener("click", function () { sortBy(table, column, th); });
      th.addEventListener("keydown", function (e) { if (e.key === "Enter") { sortBy(table, column, th); } });
    });
  });
}());
"""



def _sort_value(x) -> str:
    """A number as the script reads it back (``Number(...)``); empty for None and NaN, which sort last."""
    if x is None or math.isnan(float(x)):
        return ""
    x = float(x)
    return repr(x) if math.isfinite(x) else ("Infinity" if x > 0 else "-Infinity")


def _cell(value) -> str:
    """One ``<td>``: a number shown to 4 significant digits with its raw value in ``data-sort``; ``(text, number)``
    pairs show the text and sort by the number; None and NaN show "n/a" and sort last."""
    if isinstance(value, tuple):
        text, raw = value
        return f'<td data-sort="{_sort_value(raw)}">{html.escape(str(text))}</td>'
    if isinstance(value, (bool, np.bool_)):
        return f'<td data-sort="{int(value)}">{"yes" if value else "no"}</td>'
    if value is None or isinstance(value, numbers.Real):
        text = "n/a" if value is None or math.isnan(value) else f"{float(value):.4g}"
        return f'<td data-sort="{_sort_value(value)}">{text}</td>'
    return f"<td>{html.escape(str(value))}</td>"


class HtmlDocument:
    """A self-contained HTML page built in order: headings, text, sortable tables, embedded figures.

    Parameters
    ----------
    title : str
        The page's title and first heading.
    """

    def __init__(self, title: str):
        self.title = title
        self._parts: list[str] = [f"<h1>{html.escape(title)}</h1>"]

    def heading(self, text: str, level: int = 2) -> None:
        """A section heading (``level`` 2 or 3)."""
        self._parts.append(f"<h{level}>{html.escape(text)}</h{level}>")

    def paragraph(self, text: str) -> None:
        """A paragraph of plain text."""
        self._parts.append(f"<p>{html.escape(text)}</p>")

    def items(self, lines: Sequence[str]) -> None:
        """A bulleted list (nothing when ``lines`` is empty)."""
        if lines:
            self._parts.append("<ul>" + "".join(f"<li>{html.escape(s)}</li>" for s in lines) + "</ul>")

    def table(self, columns: Sequence[str], rows: Sequence[Sequence], caption: str | None = None) -> None:
        """A sortable table; each value a number, text, None or a ``(text, number)`` pair (see :func:`_cell`)."""
        head = "".join(f'<th scope="col">{html.escape(str(c))}</th>' for c in columns)
        body = "".join("<tr>" + "".join(_cell(v) for v in row) + "</tr>" for row in rows)
        cap = f"<caption>{html.escape(caption)}</caption>" if caption else ""
        self._parts.append(f'<div class="scroll"><table class="sortable">{cap}<thead><tr>{head}</tr></thead>'
                           f"<tbody>{body}</tbody></table></div>")

    def frame(self, frame, caption: str | None = None) -> None:
        """A pandas DataFrame as a sortable table (its index left out)."""
        self.table([str(c) for c in frame.columns], list(frame.itertuples(index=False, name=None)), caption)

    def figure(self, png: bytes, caption: str) -> None:
        """A PNG image (e.g. :func:`shaketable.figures.style.png_bytes` of a figure), embedded as base64 with its
        caption."""
        data = base64.b64encode(png).decode("ascii")
        alt = html.escape(caption, quote=True)
        self._parts.append(f'<figure><img src="data:image/png;base64,{data}" alt="{alt}">'
                           f"<figcaption>{html.escape(caption)}</figcaption></figure>")

    def render(self) -> str:
        """The whole page as text."""
        return ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
                "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">"
                f"<title>{html.escape(self.title)}</title><style>{_CSS}</style></head><body>\n"
                + "\n".join(self._parts) + f"\n<script>{_JS}</script>\n</body></html>\n")

    def write(self, path: Path) -> Path:
        """Write the page to ``path`` atomically (:func:`shaketable.output.write_text`); returns the path."""
        return write_text(Path(path), self.render())

"""Static, self-contained HTML pages (no network): the leaderboard and the report share one
look and one table sorter (a few lines of plain JavaScript, clicking a header sorts by it)."""

from __future__ import annotations

import html
import math
from collections.abc import Sequence

STYLE = """
body { font-family: system-ui, sans-serif; margin: 2em auto; max-width: 1200px; color: #222; }
table { border-collapse: collapse; margin: 1em 0; font-size: 0.9em; }
th, td { border: 1px solid #ccc; padding: 0.3em 0.6em; text-align: right; }
th { background: #eee; cursor: pointer; user-select: none; }
th.sorted-asc::after { content: " \\25B2"; } th.sorted-desc::after { content: " \\25BC"; }
td.text, th.text { text-align: left; }
img { max-width: 100%; } figure { margin: 1em 0; } figcaption { color: #555; }
details { margin: 0.5em 0; } pre { background: #f6f6f6; padding: 0.5em; overflow-x: auto; }
.note { color: #555; }
"""

SORTER = """
document.querySelectorAll("table.sortable").forEach(function (table) {
  table.querySelectorAll("th").forEach(function (th, column) {
    th.addEventListener("click", function () {
      var body = table.tBodies[0], rows = Array.from(body.rows);
      var ascending = !th.classList.contains("sorted-asc");
      table.querySelectorAll("th").forEach(function (h) {
        h.classList.remove("sorted-asc", "sorted-desc");
      });
      th.classList.add(ascending ? "sorted-asc" : "sorted-desc");
      rows.sort(function (a, b) {
        var x = a.cells[column].dataset.value, y = b.cells[column].dataset.value;
        var nx = parseFloat(x), ny = parseFloat(y);
        var order = (isNaN(nx) || isNaN(ny)) ? x.localeCompare(y) : nx - ny;
        return ascending ? order : -order;
      });
      rows.forEach(function (row) { body.appendChild(row); });
    });
  });
});
"""


def escape(text: object) -> str:
    return html.escape(str(text))


def page(title: str, body: str, head: str = "") -> str:
    """A complete page: `body` is HTML; `head` adds to the head (e.g. a script)."""
    return (
        "<!DOCTYPE html>\n<html lang='en'><head><meta charset='utf-8'>"
        f"<title>{escape(title)}</title><style>{STYLE}</style>{head}</head>"
        f"<body><h1>{escape(title)}</h1>\n{body}\n<script>{SORTER}</script></body></html>\n"
    )


def cell(value: object, shown: str | None = None) -> str:
    """A table cell that sorts by `value` and shows `shown` (default: the value)."""
    if isinstance(value, float) and math.isnan(value):
        return "<td data-value=''>–</td>"
    is_text = isinstance(value, str)
    css = " class='text'" if is_text else ""
    text = escape(value if shown is None else shown)
    return f"<td{css} data-value='{escape(value)}'>{text}</td>"


def table(
    headers: Sequence[str], rows: Sequence[Sequence[str]], table_id: str, text: Sequence[int] = ()
) -> str:
    """A sortable table of pre-rendered cells (`cell`); `text` columns align left."""
    head = "".join(
        f"<th class='text'>{escape(h)}</th>" if i in text else f"<th>{escape(h)}</th>"
        for i, h in enumerate(headers)
    )
    body = "".join(f"<tr>{''.join(r)}</tr>" for r in rows)
    return (
        f"<table class='sortable' id='{escape(table_id)}'><thead><tr>{head}</tr></thead>"
        f"<tbody>{body}</tbody></table>"
    )

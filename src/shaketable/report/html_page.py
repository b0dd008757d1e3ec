"""A report's Markdown as self-contained HTML (figures inlined), and the report's files."""

from __future__ import annotations

import base64
import html
import json
import re
from pathlib import Path
from typing import Any

from shaketable.output.files import json_safe

# The appendix: collapsed in HTML, plain sections in Markdown (which passes the tags through).
APPENDIX_END = "</details>"
# The verdict matrix's marks (matrix.MARK) and the class that colours their cell.
CELL_CLASS = (("✓ ", "agree"), ("✗ ", "differ"), ("~ not resolved", "unresolved"))


def appendix_start(summary: str) -> str:
    return f"<details><summary>{html.escape(summary)}</summary>"


def _inline(text: str) -> str:
    """Escaped text with **bold** kept."""
    return re.sub(r"\*\*(.+?)\*\*", r"<strong>\1</strong>", html.escape(text))


def _cell(tag: str, text: str) -> str:
    cls = next((c for mark, c in CELL_CLASS if text.startswith(mark)), None)
    if cls is None or tag != "td":
        return f"<{tag}>{_inline(text)}</{tag}>"
    # a verdict: its word on one line, its figure unbroken below
    word, _, figure = text.partition(": ")
    below = f'<br><span class="fig">{_inline(figure)}</span>' if figure else ""
    return f'<td class="{cls}"><b>{_inline(word)}</b>{below}</td>'



def _img_tag(path: Path) -> str:
    data = base64.b64encode(path.read_bytes()).decode("ascii")
    return f'<img alt="{html.escape(path.stem)}" src="data:image/png;base64,{data}">'


def markdown_to_html(md: str, base: Path) -> str:
    """A small Markdown subset (headings, tables, paragraphs, images) to self-contained HTML."""
    out, table, items = [], [], []

    def flush_list() -> None:
        if items:
            out.append("<ul>" + "".join(f"<li>{_inline(i)}</li>" for i in items) + "</ul>")
            items.clear()

    def flush_table() -> None:
        if not table:
            return
        cells = [[c.strip() for c in row.strip("|").split("|")] for row in table
                 if not re.match(r"^\|[-|: ]+\|$", row)]
        verdict = any(c.startswith(tuple(m for m, _ in CELL_CLASS)) for row in cells[1:]
                      for c in row)
        out.append('<table class="verdict">' if verdict else "<table>")
        for i, row in enumerate(cells):
            tag = "th" if i == 0 else "td"
            out.append("<tr>" + "".join(_cell(tag, c) for c in row) + "</tr>")
        out.append("</table>")
        table.clear()

    for line in md.splitlines():
        if line.startswith("|"):
            table.append(line)
            continue
        flush_table()
        if line.startswith("- "):
            items.append(line[2:])
            continue
        flush_list()
        m = re.match(r"^!\[(.*)\]\((.*)\)$", line)
        if m:
            out.append(f"<figure>{_img_tag(base / m.group(2))}"
                       f"<figcaption>{html.escape(m.group(1))}</figcaption></figure>")
        elif line.startswith(("<details>", APPENDIX_END)):
            out.append(line)  # written by appendix_start, already escaped
        elif line.startswith("#"):
            level = len(line) - len(line.lstrip("#"))
            out.append(f"<h{level}>{html.escape(line[level:].strip())}</h{level}>")
        elif line.strip():
            out.append(f"<p>{_inline(line)}</p>")
    flush_table()
    flush_list()
    # Okabe and Ito's colour-blind-safe blue and vermilion, lightened for a cell's background;
    # the cell's text carries the verdict too.
    style = ("body{font-family:sans-serif;max-width:1360px;margin:1em auto;line-height:1.35}"
             "h1{font-size:150%;margin:.3em 0}"
             "table{border-collapse:collapse;margin:.6em 0;font-size:85%}"
             "td,th{border:1px solid #bbb;padding:3px 6px;vertical-align:top}th{background:#eee}"
             "td.agree{background:#cfe5f5}td.differ{background:#f8d3bd}"
             "td.unresolved{background:#e9e9e9}span.fig{white-space:nowrap}"
             "ul{margin:.4em 0}li{margin:.1em 0}"
             "details{margin:1em 0}summary{font-weight:bold;cursor:pointer}"
             "img{max-width:100%}figcaption{font-size:90%;color:#444}")
    title = next((line[2:] for line in md.splitlines() if line.startswith("# ")), "report")
    return ("<!DOCTYPE html><html><head><meta charset='utf-8'><title>"
            f"{html.escape(title)}</title><style>{style}</style></head><body>"
            + "\n".join(out) + "</body></html>")


def write_outputs(out_dir: Path, md: str, results_json: dict[str, Any]) -> dict[str, Path]:
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = {"md": out_dir / "report.md", "html": out_dir / "report.html",
             "json": out_dir / "results.json"}
    paths["md"].write_text(md)
    paths["html"].write_text(markdown_to_html(md, out_dir))
    paths["json"].write_text(json.dumps(json_safe(results_json), indent=2) + "\n")
    return paths

"""A report's Markdown as self-contained HTML (figures inlined), and the report's files."""

from __future__ import annotations

import base64
import html
import json
import re
from pathlib import Path
from typing import Any

from shaketable.experiment.output import json_safe


def _img_tag(path: Path) -> str:
    data = base64.b64encode(path.read_bytes()).decode("ascii")
    return f'<img alt="{html.escape(path.stem)}" src="data:image/png;base64,{data}">'


def markdown_to_html(md: str, base: Path) -> str:
    """A small Markdown subset (headings, tables, paragraphs, images) to self-contained HTML."""
    out, table = [], []

    def flush_table() -> None:
        if not table:
            return
        cells = [[c.strip() for c in row.strip("|").split("|")] for row in table
                 if not re.match(r"^\|[-| ]+\|$", row)]
        out.append("<table>")
        for i, row in enumerate(cells):
            tag = "th" if i == 0 else "td"
            out.append("<tr>" + "".join(f"<{tag}>{html.escape(c)}</{tag}>" for c in row)
                       + "</tr>")
        out.append("</table>")
        table.clear()

    for line in md.splitlines():
        if line.startswith("|"):
            table.append(line)
            continue
        flush_table()
        m = re.match(r"^!\[(.*)\]\((.*)\)$", line)
        if m:
            out.append(f"<figure>{_img_tag(base / m.group(2))}"
                       f"<figcaption>{html.escape(m.group(1))}</figcaption></figure>")
        elif line.startswith("#"):
            level = len(line) - len(line.lstrip("#"))
            out.append(f"<h{level}>{html.escape(line[level:].strip())}</h{level}>")
        elif line.strip():
            # **bold** (the lab statements' verdicts) survives into the HTML
            text = re.sub(r"\*\*(.+?)\*\*", r"<strong>\1</strong>", html.escape(line))
            out.append(f"<p>{text}</p>")
    flush_table()
    style = ("body{font-family:sans-serif;max-width:1200px;margin:2em auto;line-height:1.4}"
             "table{border-collapse:collapse;margin:1em 0;font-size:90%}"
             "td,th{border:1px solid #bbb;padding:3px 7px}th{background:#eee}"
             "img{max-width:100%}figcaption{font-size:90%;color:#444}")
    return ("<!DOCTYPE html><html><head><meta charset='utf-8'><title>shaketable comparison"
            f"</title><style>{style}</style></head><body>" + "\n".join(out) + "</body></html>")


def write_outputs(out_dir: Path, md: str, results_json: dict[str, Any]) -> dict[str, Path]:
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = {"md": out_dir / "report.md", "html": out_dir / "report.html",
             "json": out_dir / "results.json"}
    paths["md"].write_text(md)
    paths["html"].write_text(markdown_to_html(md, out_dir))
    paths["json"].write_text(json.dumps(json_safe(results_json), indent=2) + "\n")
    return paths

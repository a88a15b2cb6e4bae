"""Rendering the block model: one self-contained HTML page and the same report in Markdown."""

from __future__ import annotations

import base64
import html
import re

import pandas as pd

from .blocks import Code, Figure, Heading, Section, Table, Text

__all__ = ["CSS", "render_html", "render_markdown", "markdown_table"]

_INLINE = re.compile(r"`([^`]+)`|\*\*([^*]+)\*\*")

CSS = """
body{font-family:system-ui,-apple-system,"Segoe UI",Roboto,Helvetica,Arial,sans-serif;
 max-width:1180px;margin:2em auto;padding:0 1.2em;color:#1d1d1f;line-height:1.45}
h1{font-size:1.9em;margin-bottom:.2em}h2{border-bottom:2px solid #e3e3e3;padding-bottom:.2em;
 margin-top:2em}h3{margin-top:1.6em}
nav{background:#f6f8fa;border:1px solid #e1e4e8;border-radius:6px;padding:.5em 1em}
nav a{margin-right:1.2em;text-decoration:none;color:#0b62a3}
.table{overflow-x:auto;max-width:100%;margin:1em 0}
table{border-collapse:separate;border-spacing:0;font-size:.88em;font-variant-numeric:tabular-nums}
caption{caption-side:top;text-align:left;font-weight:600;padding:.3em 0;position:sticky;left:0;
 max-width:min(1180px,calc(100vw - 3em))}
th,td{border:1px solid #d8dde3;border-width:0 1px 1px 0;padding:.28em .6em;text-align:left;
 vertical-align:top;white-space:nowrap;background:#fff}
tr>:first-child{border-left-width:1px}thead th{border-top-width:1px}
th{background:#f0f3f6}tbody tr:nth-child(even) td{background:#fafbfc}
tbody tr.ok td{background:#e7f5e9}tbody tr.bad td{background:#fdeaea}
tbody tr.warn td{background:#fff4d6}
th:first-child,td:first-child{position:sticky;left:0;z-index:1;box-shadow:1px 0 0 #d8dde3}
figure{margin:1.2em 0}img{max-width:100%;height:auto;border:1px solid #eee}
figcaption{font-size:.9em;color:#444;margin-top:.3em}
code{font-family:ui-monospace,"SFMono-Regular",Menlo,Consolas,monospace;font-size:.92em;
 background:#f3f4f6;padding:.05em .3em;border-radius:3px}
pre{background:#f6f8fa;border:1px solid #e1e4e8;border-radius:6px;padding:.8em;overflow-x:auto}
pre code{background:none;padding:0}
"""


# ---------------------------------------------------------------------------------------------
# HTML


def _inline_html(text: str) -> str:
    out, last = [], 0
    for m in _INLINE.finditer(text):
        out.append(html.escape(text[last:m.start()]))
        if m.group(1) is not None:
            out.append(f"<code>{html.escape(m.group(1))}</code>")
        else:
            out.append(f"<strong>{html.escape(m.group(2))}</strong>")
        last = m.end()
    out.append(html.escape(text[last:]))
    return "".join(out)


def _table_html(t: Table) -> str:
    head = "".join(f"<th>{html.escape(str(c))}</th>" for c in t.frame.columns)
    body = []
    for k, row in enumerate(t.frame.itertuples(index=False)):
        cls = (f' class="{html.escape(t.row_classes[k])}"' if t.row_classes and t.row_classes[k]
               else "")
        body.append(f"<tr{cls}>" + "".join(f"<td>{html.escape(str(v))}</td>" for v in row)
                    + "</tr>")
    cap = f"<caption>{_inline_html(t.caption)}</caption>" if t.caption else ""
    return (f'<div class="table"><table>{cap}<thead><tr>{head}</tr></thead>'
            f"<tbody>{''.join(body)}</tbody></table></div>")


def _block_html(b) -> str:
    if isinstance(b, Text):
        return f"<p>{_inline_html(b.text)}</p>"
    if isinstance(b, Heading):
        return f"<h3>{_inline_html(b.text)}</h3>"
    if isinstance(b, Code):
        return f"<pre><code>{html.escape(b.text)}</code></pre>"
    if isinstance(b, Table):
        return _table_html(b)
    if isinstance(b, Figure):
        data = base64.b64encode(b.png).decode("ascii")
        return (f'<figure id="fig-{html.escape(b.name)}"><img src="data:image/png;base64,{data}" '
                f'alt="{html.escape(b.alt or b.name)}"><figcaption>{_inline_html(b.caption)}'
                "</figcaption></figure>")
    raise TypeError(f"unknown block {type(b).__name__}")


def render_html(title: str, sections: list[Section]) -> str:
    """One self-contained HTML document (inline CSS, figures as data URIs, no scripts)."""
    nav = "".join(f'<a href="#{s.anchor}">{_inline_html(s.title)}</a>' for s in sections)
    body = []
    for s in sections:
        body.append(f'<section id="{s.anchor}"><h2>{_inline_html(s.title)}</h2>')
        body += [_block_html(b) for b in s.blocks]
        body.append("</section>")
    return ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">"
            f"<title>{html.escape(title)}</title><style>{CSS}</style></head><body>"
            f"<h1>{html.escape(title)}</h1><nav>{nav}</nav>\n" + "\n".join(body)
            + "\n</body></html>\n")


# ---------------------------------------------------------------------------------------------
# Markdown


def _md_cell(v: str) -> str:
    return str(v).replace("\\", "\\\\").replace("|", "\\|").replace("\n", " ")


def markdown_table(frame: pd.DataFrame) -> str:
    """A GitHub-flavoured Markdown table of string cells (no ``tabulate`` needed)."""
    head = "| " + " | ".join(_md_cell(c) for c in frame.columns) + " |"
    rule = "|" + "|".join("---" for _ in frame.columns) + "|"
    rows = ["| " + " | ".join(_md_cell(v) for v in row) + " |"
            for row in frame.itertuples(index=False)]
    return "\n".join([head, rule, *rows])


def _block_md(b, figures_dir: str) -> str:
    if isinstance(b, Text):
        return b.text
    if isinstance(b, Heading):
        return f"### {b.text}"
    if isinstance(b, Code):
        return f"```sh\n{b.text}\n```"
    if isinstance(b, Table):
        cap = f"**{b.caption}**\n\n" if b.caption else ""
        return cap + markdown_table(b.frame)
    if isinstance(b, Figure):
        return f"![{b.alt or b.name}]({figures_dir}/{b.name}.png)\n\n*{b.caption}*"
    raise TypeError(f"unknown block {type(b).__name__}")


def render_markdown(title: str, sections: list[Section], figures_dir: str = "figures") -> str:
    """The same report in Markdown; figures referenced as ``figures_dir/<name>.png``."""
    out = [f"# {title}", ""]
    out += [f"- [{s.title}](#{s.anchor})" for s in sections]
    for s in sections:
        out += ["", f'<a id="{s.anchor}"></a>', "", f"## {s.title}", ""]
        for b in s.blocks:
            out += [_block_md(b, figures_dir), ""]
    return "\n".join(out).rstrip() + "\n"

"""A self-contained HTML page: sections of paragraphs, tables and figures, the figures embedded
as base64 PNG, the style inline; nothing is fetched when the page is opened."""

from __future__ import annotations

import base64
import html
import math
from dataclasses import dataclass, field

STYLE = """
body { font-family: "DejaVu Sans", Arial, sans-serif; margin: 0 auto; max-width: 1100px;
       padding: 1em 2em; color: #222; line-height: 1.4; }
h1 { border-bottom: 2px solid #444; padding-bottom: .2em; }
h2 { border-bottom: 1px solid #bbb; margin-top: 2em; }
h3 { margin-top: 1.4em; }
table { border-collapse: collapse; margin: .6em 0 1em; font-size: 0.85em; }
th, td { border: 1px solid #ccc; padding: 2px 6px; text-align: left; vertical-align: top; }
th { background: #f0f0f0; }
td.num { text-align: right; font-variant-numeric: tabular-nums; }
tr.warning td { background: #fff4d6; }
tr.error td { background: #fde0e0; }
figure { margin: 1em 0 1.6em; display: block; }
figure img { display: block; max-width: 100%; height: auto; border: 1px solid #ddd; }
figcaption { font-size: 0.85em; color: #444; margin-top: .3em; max-width: 900px; }
p.note { font-size: 0.85em; color: #666; }
nav ul { columns: 3; font-size: 0.9em; }
"""


@dataclass
class Figure:
    """A PNG figure and the caption that says what to look at."""

    png: bytes
    caption: str
    alt: str

    def render(self) -> str:
        data = base64.b64encode(self.png).decode("ascii")
        return (
            f'<figure><img alt="{html.escape(self.alt)}" src="data:image/png;base64,{data}">'
            f"<figcaption>{html.escape(self.caption)}</figcaption></figure>"
        )


def _cell(v: object) -> str:
    if isinstance(v, float):
        if not math.isfinite(v):
            return '<td class="num">-</td>'
        text = f"{v:.4g}" if (v == 0 or 1e-3 <= abs(v) < 1e5) else f"{v:.4e}"
        return f'<td class="num">{text}</td>'
    if isinstance(v, int) and not isinstance(v, bool):
        return f'<td class="num">{v}</td>'
    return f"<td>{html.escape('' if v is None else str(v))}</td>"


@dataclass
class Table:
    """A table; ``row_class`` gives a CSS class per row (``warning``, ``error``)."""

    columns: list[str]
    rows: list[list[object]]
    caption: str = ""
    row_class: list[str] = field(default_factory=list)

    def render(self) -> str:
        head = "".join(f"<th>{html.escape(c)}</th>" for c in self.columns)
        body = []
        for i, r in enumerate(self.rows):
            cls = self.row_class[i] if i < len(self.row_class) and self.row_class[i] else ""
            attr = f' class="{cls}"' if cls else ""
            body.append(f"<tr{attr}>" + "".join(_cell(v) for v in r) + "</tr>")
        cap = f"<caption>{html.escape(self.caption)}</caption>" if self.caption else ""
        return f"<table>{cap}<thead><tr>{head}</tr></thead><tbody>{''.join(body)}</tbody></table>"


@dataclass
class Paragraph:
    """Plain text (escaped); ``note`` renders it smaller."""

    text: str
    note: bool = False

    def render(self) -> str:
        cls = ' class="note"' if self.note else ""
        return f"<p{cls}>{html.escape(self.text)}</p>"


@dataclass
class Heading:
    """A sub-heading inside a section."""

    text: str

    def render(self) -> str:
        return f"<h3>{html.escape(self.text)}</h3>"


@dataclass
class Section:
    """A top-level section (``id`` is its anchor)."""

    id: str
    title: str
    items: list[Figure | Table | Paragraph | Heading]

    def render(self) -> str:
        inner = "\n".join(i.render() for i in self.items)
        return (
            f'<section id="{html.escape(self.id)}"><h2>{html.escape(self.title)}</h2>\n'
            f"{inner}\n</section>"
        )


def render_page(title: str, intro: list[str], sections: list[Section]) -> str:
    """The whole page: title, introduction, a table of contents and the sections."""
    toc = "".join(
        f'<li><a href="#{html.escape(s.id)}">{html.escape(s.title)}</a></li>' for s in sections
    )
    paras = "".join(f"<p>{html.escape(p)}</p>" for p in intro)
    body = "\n".join(s.render() for s in sections)
    return (
        "<!DOCTYPE html>\n"
        f'<html lang="en"><head><meta charset="utf-8"><title>{html.escape(title)}</title>'
        '<meta name="viewport" content="width=device-width, initial-scale=1">'
        f"<style>{STYLE}</style></head>\n<body>\n<h1>{html.escape(title)}</h1>\n{paras}\n"
        f"<nav><ul>{toc}</ul></nav>\n{body}\n</body></html>\n"
    )

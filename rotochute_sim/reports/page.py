"""A self-contained HTML page: headings, a verdict, tables and plotly figures, readable offline from the file alone.

plotly.js (from the installed plotly package) is written into the page once, in its head;
each figure is a div drawn by it, no CDN, no other file. Static exports (PNG, SVG) sit
beside the page and are linked under their figure. A small script at the end writes the
page's width, each figure's box and any script error into ``<pre id="page-probe">`` (hidden),
which the browser tests read back with ``chromium --dump-dom``.
"""

from __future__ import annotations

import html
from collections.abc import Sequence
from pathlib import Path

import plotly.io as pio
import plotly.offline

STYLE = """
body{font-family:system-ui,-apple-system,Segoe UI,Helvetica,Arial,sans-serif;color:#222;max-width:1180px;
margin:0 auto;padding:12px 24px 48px;line-height:1.45;box-sizing:border-box}
h1{font-size:1.6em;margin:.4em 0}h2{font-size:1.25em;margin:1.4em 0 .4em;border-bottom:1px solid #ddd}
h3{font-size:1.05em;margin:1em 0 .3em}
#verdict{font-size:1.2em;background:#f3f7fb;border-left:5px solid #1f77b4;padding:.6em .9em;margin:.6em 0}
.figure{margin:.4em 0 1.2em;width:100%}.caption{font-size:.9em;color:#555;margin:.2em 0}
.caption a{margin-right:.6em}.table{overflow-x:auto;max-width:100%}
table{border-collapse:collapse;margin:.5em 0;font-size:.92em}caption{text-align:left;color:#555;padding:2px 0}
td,th{border:1px solid #ccc;padding:3px 8px;text-align:right}th{background:#f4f4f4}td:first-child{text-align:left}
nav ol{padding-left:1.4em}code{background:#f4f4f4;padding:0 3px}.note{color:#8a5a00}
"""

_ERRORS = "<script>window.__pageErrors=[];window.addEventListener('error',function(e){window.__pageErrors.push(String(e.message||e))});</script>"

_PROBE = """<pre id="page-probe" style="display:none"></pre><script>
function __probe(){var f=[].slice.call(document.querySelectorAll('.figure')).map(function(d){
var r=d.getBoundingClientRect();var p=d.querySelector('.plotly-graph-div');
return {id:d.id,x:r.left+window.scrollX,y:r.top+window.scrollY,w:r.width,h:r.height,
drawn:!!(p&&p.querySelector('.main-svg'))}});
document.getElementById('page-probe').textContent=JSON.stringify({scrollWidth:document.documentElement.scrollWidth,
height:Math.ceil(document.body.getBoundingClientRect().bottom+window.scrollY),figures:f,errors:window.__pageErrors});}
window.addEventListener('load',function(){setTimeout(__probe,200)});</script>"""


class Page:
    """An HTML page under construction: add blocks in reading order, then write()."""

    def __init__(self, title: str):
        self.title = title
        self.blocks: list[str] = []
        self.n_figures = 0

    def verdict(self, sentence: str, numbers_html: str = "") -> None:
        """The page's finding in one sentence (id="verdict"), then the numbers behind it."""
        self.blocks.append(f"<p id='verdict'>{html.escape(sentence)}</p>{numbers_html}")

    def heading(self, text: str, level: int = 2) -> None:
        """A section heading."""
        self.blocks.append(f"<h{level}>{html.escape(text)}</h{level}>")

    def text(self, text: str, cls: str = "") -> None:
        """A paragraph of plain text."""
        c = f" class='{cls}'" if cls else ""
        self.blocks.append(f"<p{c}>{html.escape(text)}</p>")

    def raw(self, html_text: str) -> None:
        """HTML already escaped (tables, links)."""
        self.blocks.append(html_text)

    def figure(self, fig, caption: str = "", exports: Sequence[Path] = ()) -> None:
        """A plotly figure drawn in the page (zoom, pan, hover), its caption and links to its static exports."""
        self.n_figures += 1
        fid = f"fig{self.n_figures}"
        height = int(fig.layout.height or 450)
        div = pio.to_html(
            fig,
            full_html=False,
            include_plotlyjs=False,
            div_id=fid,
            default_width="100%",
            default_height=f"{height}px",
            config={"responsive": True, "displaylogo": False, "scrollZoom": False},
        )
        links = "".join(f"<a href='{html.escape(p.name)}'>{p.suffix[1:].upper()}</a>" for p in exports)
        cap = f"<p class='caption'>{html.escape(caption)} {links}</p>" if caption or links else ""
        self.blocks.append(f"<div class='figure' id='box-{fid}'>{div}{cap}</div>")

    def html(self) -> str:
        """The whole page as one string (plotly.js inline once if there is a figure)."""
        lib = f"<script>{plotly.offline.get_plotlyjs()}</script>" if self.n_figures else ""
        return (
            "<!doctype html><html lang='en'><head><meta charset='utf-8'>"
            "<meta name='viewport' content='width=device-width, initial-scale=1'>"
            f"<title>{html.escape(self.title)}</title><style>{STYLE}</style>{_ERRORS}{lib}</head><body>"
            f"<h1>{html.escape(self.title)}</h1>\n" + "\n".join(self.blocks) + _PROBE + "</body></html>\n"
        )

    def write(self, directory: str | Path, name: str = "index.html") -> Path:
        """Write the page as directory/name; returns its path."""
        d = Path(directory)
        d.mkdir(parents=True, exist_ok=True)
        p = d / name
        p.write_text(self.html(), encoding="utf-8")
        return p

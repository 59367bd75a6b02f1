"""Render a :class:`slabtrack.report.document.Document` with jinja2 templates.

``templates/report.html.j2`` gives one self-contained HTML file (inline CSS, figures as data
URIs, no script, no external resource); ``templates/report.md.j2`` gives Markdown. Both walk
the same document, so the two formats say the same things.
"""

from __future__ import annotations

import jinja2

from .document import Document

__all__ = ["render", "render_html", "render_markdown", "CSS"]

CSS = """
body{font-family:system-ui,-apple-system,"Segoe UI",Helvetica,Arial,sans-serif;margin:1.5em auto;
max-width:1250px;padding:0 1em;color:#222;line-height:1.4}
h1{font-size:1.6em;border-bottom:2px solid #446;padding-bottom:.2em}
h2{font-size:1.25em;margin-top:1.6em;border-bottom:1px solid #bbc}
table{border-collapse:collapse;margin:.6em 0;font-size:.86em}
th,td{border:1px solid #bbb;padding:.2em .45em;vertical-align:top;text-align:left}
th{background:#e8eaf2}
tr:nth-child(even) td{background:#f7f7fa}
caption{caption-side:top;text-align:left;font-size:.95em;padding:.3em 0;color:#333}
pre{background:#f4f4f6;border:1px solid #ccc;padding:.6em;overflow:auto;font-size:.82em;
max-height:32em}
figure{margin:1em 0;border:1px solid #ddd;padding:.5em;background:#fff}
figure img{max-width:100%;height:auto;display:block}
figcaption{font-size:.9em;color:#333;margin-top:.3em}
.warning{background:#fff4d6;border:1px solid #d9a400;padding:.6em 1em;margin:1em 0}
.v-reproduced{background:#dff3df!important;font-weight:bold}
.v-not-reproduced{background:#f8dada!important;font-weight:bold}
.v-contradicted{background:#f8dada!important;font-weight:bold}
.v-undecided{background:#fdf3d0!important}
.v-not-tested{background:#ececec!important;color:#555}
.small{font-size:.85em;color:#444}
.wide{overflow-x:auto}
.nowrap td{white-space:nowrap}
"""


def _md_cell(x) -> str:
    return str(x).replace("|", "\\|").replace("\n", " ")


def _md_alt(text) -> str:
    return str(text).replace("[", "\\[").replace("]", "\\]")


def _css_token(text) -> str:
    return str(text).replace(" ", "-")


def _env(autoescape: bool) -> jinja2.Environment:
    env = jinja2.Environment(loader=jinja2.PackageLoader("slabtrack.report", "templates"),
                             autoescape=autoescape, undefined=jinja2.StrictUndefined,
                             trim_blocks=True, lstrip_blocks=True, keep_trailing_newline=True)
    env.filters.update(md_cell=_md_cell, md_alt=_md_alt, css_token=_css_token)
    return env


def render_html(doc: Document) -> str:
    """The document as one self-contained HTML page."""
    return _env(True).get_template("report.html.j2").render(doc=doc, css=CSS)


def render_markdown(doc: Document) -> str:
    """The document as Markdown (figures as links to their ``src``)."""
    return _env(False).get_template("report.md.j2").render(doc=doc)


def render(doc: Document, fmt: str) -> str:
    """``fmt`` is ``"html"`` or ``"md"``."""
    return render_html(doc) if fmt == "html" else render_markdown(doc)

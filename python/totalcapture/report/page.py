"""The report page: sections of HTML around the plots, tables, overlays and the viewer."""
from __future__ import annotations

import html
import json
from typing import Any, Iterable, Sequence

STYLE = """
body{font:14px/1.45 system-ui,-apple-system,"Segoe UI",sans-serif;margin:0 auto;max-width:1100px;padding:18px;color:#222}
h1{font-size:22px;margin:0 0 4px} h2{font-size:17px;margin:26px 0 8px;border-bottom:1px solid #ddd;padding-bottom:3px}
h3{font-size:15px;margin:16px 0 6px} .muted{color:#666} table{border-collapse:collapse;margin:6px 0}
td,th{border:1px solid #ddd;padding:3px 8px;text-align:left;vertical-align:top;font-size:13px} th{background:#f4f5f7}
.kv td:first-child{font-weight:600;white-space:nowrap} details{margin:6px 0} summary{cursor:pointer}
.viewer canvas{width:960px;max-width:100%;height:540px;border:1px solid #ccc;display:block}
.controls{display:flex;gap:10px;align-items:center;margin:6px 0} .controls input{flex:1}
.strip{display:flex;gap:6px;overflow-x:auto;padding-bottom:6px} .strip figure{margin:0}
.strip img{height:220px;display:block;border:1px solid #ccc} .strip figcaption{font-size:11px;color:#555}
.plot svg{max-width:100%;height:auto} .warn{color:#9a3b00}
"""


def esc(v: Any) -> str:
    return html.escape(str(v))


def table(rows: Iterable[Sequence[Any]], header: Sequence[str] = (), cls: str = "") -> str:
    head = "<tr>" + "".join(f"<th>{esc(h)}</th>" for h in header) + "</tr>" if header else ""
    body = "".join("<tr>" + "".join(f"<td>{esc(c)}</td>" for c in r) + "</tr>" for r in rows)
    return f'<table class="{cls}">{head}{body}</table>'


def key_values(d: dict) -> str:
    """A two-column table of a dict; nested values as compact JSON."""
    rows = [(k, v if isinstance(v, (str, int, float)) or v is None else json.dumps(v)) for k, v in d.items()]
    return table(rows, cls="kv")


def page(title: str, subtitle: str, sections: Sequence[tuple[str, str]]) -> str:
    body = "".join(f'<section><h2>{esc(name)}</h2>{content}</section>\n' for name, content in sections)
    return (f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
            f'<meta name="viewport" content="width=device-width, initial-scale=1">'
            f"<title>{esc(title)}</title><style>{STYLE}</style></head>\n"
            f'<body><h1>{esc(title)}</h1><p class="muted">{esc(subtitle)}</p>\n{body}</body></html>\n')

"""HTML pieces shared by the report pages: number formatting, escaping, tables, status
cells, embedded PNG figures, source notes and the page shell (inline CSS, no network)."""

from __future__ import annotations

import base64
import html
import math
from pathlib import Path
from typing import Any

import cv2
import numpy as np

NOT_RUN = "not run"


CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Roboto,sans-serif;margin:0;color:#1d2430;background:#f6f7f9}
header{background:#1f3a5f;color:#fff;padding:16px 28px}header h1{margin:0;font-size:22px}
header p{margin:4px 0 0;opacity:.8;font-size:13px}
main{padding:12px 28px 40px;max-width:1320px}
section{background:#fff;border:1px solid #dde2e8;border-radius:8px;margin:16px 0;padding:12px 18px;overflow-x:auto}
h2{font-size:17px;margin:4px 0 10px;color:#1f3a5f}h3{font-size:14px;margin:12px 0 4px;color:#1f3a5f}
table{border-collapse:collapse;font-size:13px;margin:6px 0}
th,td{border:1px solid #dde2e8;padding:4px 8px;text-align:right;white-space:nowrap}
th{background:#eef2f6;text-align:center}td:first-child,th:first-child{text-align:left}
td.gt,th.gt{background:#f3f8ee}
.status-ok{color:#1b7a34;font-weight:600}.status-failed{color:#b3261e;font-weight:600}
.status-unreliable{color:#a15c00;font-weight:600}.notrun{color:#777;font-style:italic}
.src{font-size:11px;color:#667;margin:2px 0 8px}
figure{display:inline-block;margin:6px 10px 6px 0;vertical-align:top}
figure img{max-width:620px;max-height:360px;border:1px solid #dde2e8}
figcaption{font-size:11px;color:#556}
canvas{border:1px solid #dde2e8;background:#fbfcfd;cursor:grab}
.legend span{display:inline-block;margin-right:14px;font-size:12px}
a{color:#1f5fa8}
td:has(.reason){white-space:normal;max-width:360px;text-align:left}
"""


def fmt(v: Any) -> str:
    if v is None:
        return "–"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        v = float(v)
        if not math.isfinite(v):
            return "–"
        a = abs(v)
        return f"{v:.3g}" if a and (a < 1e-2 or a >= 1e5) else f"{v:.4g}" if a < 100 else f"{v:.1f}"
    return str(v)


def flat(d: Any, prefix: str = "", out: dict | None = None) -> dict:
    """Scalars of a nested JSON record as {"a.b": value}; short numeric lists joined."""
    out = {} if out is None else out
    if isinstance(d, dict):
        for k, v in d.items():
            flat(v, f"{prefix}{k}.", out)
        return out
    key = prefix.rstrip(".")
    if isinstance(d, (int, float, str, bool)) or d is None:
        out[key] = d
    elif isinstance(d, list) and len(d) <= 9 and all(isinstance(v, (int, float)) for v in d):
        out[key] = ", ".join(fmt(v) for v in d)
    elif isinstance(d, list):
        out[key] = f"[{len(d)} values]"
    return out


def esc(v: Any) -> str:
    return html.escape(fmt(v) if not isinstance(v, str) else v)


def status_cell(rec: dict | None) -> str:
    if rec is None:
        return f'<span class="notrun">{NOT_RUN}</span>'
    st = str(rec.get("status", "ok"))
    reason = rec.get("reason") or ""
    return f'<span class="status-{html.escape(st)}">{html.escape(st)}</span>' + (f' <span class="reason">– {html.escape(str(reason))}</span>' if reason else "")


def html_table(tid: str, cols: list[str], rows: list[list[Any]], gt_cols: set[str] = frozenset(), raw: set[int] = frozenset()) -> str:
    head = "".join(f'<th class="{"gt" if c in gt_cols else ""}">{html.escape(c)}</th>' for c in cols)
    body = []
    for r in rows:
        cells = []
        for i, (c, v) in enumerate(zip(cols, r)):
            cls = ' class="gt"' if c in gt_cols else ""
            cells.append(f"<td{cls}>{v if i in raw else esc(v)}</td>")
        body.append("<tr>" + "".join(cells) + "</tr>")
    return f'<table id="{tid}"><thead><tr>{head}</tr></thead><tbody>{"".join(body)}</tbody></table>'


def png_b64(img: np.ndarray) -> str:
    ok, buf = cv2.imencode(".png", img)
    return base64.b64encode(buf.tobytes()).decode() if ok else ""


def img_tag(img_or_path: np.ndarray | Path, caption: str, max_side: int = 900) -> str:
    if isinstance(img_or_path, Path):
        img = cv2.imread(str(img_or_path), cv2.IMREAD_COLOR)
        if img is None:
            return f'<figure><figcaption>{html.escape(caption)}: unreadable image</figcaption></figure>'
    else:
        img = img_or_path
    s = max(img.shape[:2])
    if s > max_side:
        img = cv2.resize(img, None, fx=max_side / s, fy=max_side / s, interpolation=cv2.INTER_AREA)
    return f'<figure><img alt="{html.escape(caption)}" src="data:image/png;base64,{png_b64(img)}"><figcaption>{html.escape(caption)}</figcaption></figure>'


def source_note(*paths: Any) -> str:
    ps = [str(p) for p in paths if p]
    return f'<p class="src">from {html.escape(", ".join(ps))}</p>' if ps else ""


def page(title: str, subtitle: str, body: str) -> str:
    return (f'<!DOCTYPE html><html lang="en"><head><meta charset="utf-8"><title>{html.escape(title)}</title>'
            f"<style>{CSS}</style></head><body><header><h1>{html.escape(title)}</h1><p>{subtitle}</p></header>"
            f"<main>{body}</main></body></html>\n")

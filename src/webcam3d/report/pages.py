"""The self-contained report page of one dataset: results/{ds}/report.html.

Open from disk with no network: CSS and JS inline, images embedded as base64 PNG, the 3D view
drawn on a <canvas> by inline JS. Every number is read from a workflow file (its path is shown
under each table); a stage whose files do not exist shows "not run", a stage that ran and
failed shows its status and reason.
"""

from __future__ import annotations

import html
from pathlib import Path

from webcam3d.report.collect import collect
from webcam3d.report.figures import figures_section, view_section
from webcam3d.report.html import page
from webcam3d.report.sections import (
    calibration_section,
    dataset_section,
    matching_section,
    reconstruction_section,
    sync_section,
)


def dataset_report(ds_dir: str | Path, out_html: str | Path, name: str | None = None,
                   gt_dir: str | Path | None = None) -> Path:
    """Write the self-contained report of one results/{ds}/ directory; returns out_html."""
    c = collect(ds_dir, gt_dir)
    title = f"webcam3d report: {name or c['name']}"
    sub = (f"{len(c['cameras'])} cameras, {len(c['pairs'])} pairs"
           + (f"; ground truth from {html.escape(c['gt_dir'])}" if c["gt_dir"] else "; no ground truth"))
    body = "".join([dataset_section(c), matching_section(c), calibration_section(c), sync_section(c),
                    reconstruction_section(c), view_section(c), figures_section(c)])
    out = Path(out_html)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(page(title, sub, body))
    return out

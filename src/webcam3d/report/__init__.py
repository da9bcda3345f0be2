"""Everything a person looks at: the HTML reports, every figure and the summary tables."""

from webcam3d.report.pages import (  # noqa: F401
    collect,
    dataset_report,
    gt_cameras,
    gt_sync,
    overall_error,
    stage_status,
    summary_report,
    sync_section,
    undistort_image,
)

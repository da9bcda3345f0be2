"""Everything a person looks at: the HTML reports, every figure and the summary tables.

collect reads one results/{ds}/ directory; html holds the page pieces; sections and figures
build the dataset page (pages), summary_page the index of all datasets; summary and
calibration_table write the all-datasets tables. Ground-truth comparisons come from
webcam3d.evaluation."""

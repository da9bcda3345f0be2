# Per camera pair: tentative static matches (SIFT, learned) and their robust verification
# (RANSAC, MAGSAC++) with a reliability status. Logic in webcam3d.matching / .verification.


wildcard_constraints:
    matcher="sift|learned",
    estimator="ransac|magsac",


def pair_backgrounds(wc):
    a, b = w3c.split_pair(wc.pair)
    return {
        "a": f"results/{wc.ds}/cams/{a}/background.png",
        "b": f"results/{wc.ds}/cams/{b}/background.png",
    }


def pair_extra_frames(wc):
    """Videos and sampled-frame tables of both cameras when matching.extra_frames > 0."""
    if not config["matching"]["extra_frames"]:
        return {}
    a, b = w3c.split_pair(wc.pair)
    cams = DATASETS[wc.ds]["cameras"]
    if not (cams[a].get("video") and cams[b].get("video")):
        return {}
    return {
        "video_a": cams[a]["video"],
        "video_b": cams[b]["video"],
        "frames_a": f"results/{wc.ds}/cams/{a}/frames.parquet",
        "frames_b": f"results/{wc.ds}/cams/{b}/frames.parquet",
    }


def pair_calibration(wc):
    """Single-view calibrations of both cameras, if enabled and a rule makes them."""
    if not config["verification"]["use_calibration"]:
        return {}
    if "calib_single" not in {r.name for r in workflow.rules}:
        return {}
    a, b = w3c.split_pair(wc.pair)
    return {
        "calib_a": f"results/{wc.ds}/cams/{a}/calib_single.json",
        "calib_b": f"results/{wc.ds}/cams/{b}/calib_single.json",
    }


def matcher_conf(wc):
    """The `matching.<matcher>` settings plus the shared dedup radius."""
    return config["matching"][wc.matcher] | {"dedup_px": config["matching"]["dedup_px"]}


def pair_matching_outputs(ds):
    """Every verified record of a dataset (all pairs, matchers, estimators)."""
    return expand(
        "results/{ds}/pairs/{pair}/verified_{matcher}_{estimator}.json",
        ds=ds,
        pair=pairs(ds),
        matcher=["sift", "learned"],
        estimator=["ransac", "magsac"],
    )


def matching_summary_inputs(wc):
    return pair_matching_outputs(wc.ds)


rule match_pair:
    input:
        unpack(pair_backgrounds),
        unpack(pair_extra_frames),
    output:
        matches="results/{ds}/pairs/{pair}/matches_{matcher}.parquet",
        info="results/{ds}/pairs/{pair}/matches_{matcher}.json",
    log:
        "logs/{ds}/matching/{pair}_{matcher}.log",
    benchmark:
        "logs/benchmark/{ds}/matching/{pair}_{matcher}.tsv"
    threads: 2
    params:
        conf=matcher_conf,
        extra_frames=config["matching"]["extra_frames"],
        code=code_version("matching", "io", "schemas"),
    script:
        "../workflow/scripts/match_pair.py"


rule verify_pair:
    input:
        unpack(pair_backgrounds),
        unpack(pair_calibration),
        matches="results/{ds}/pairs/{pair}/matches_{matcher}.parquet",
    output:
        verified="results/{ds}/pairs/{pair}/verified_{matcher}_{estimator}.parquet",
        record="results/{ds}/pairs/{pair}/verified_{matcher}_{estimator}.json",
        figure=report(
            "results/{ds}/pairs/{pair}/verified_{matcher}_{estimator}.png",
            caption="../workflow/report/verified_matches.rst",
            category="Matching",
            subcategory="{ds}",
        ),
    log:
        "logs/{ds}/verification/{pair}_{matcher}_{estimator}.log",
    params:
        conf=config["verification"],
        code=code_version("verification", "matching", "io", "schemas", "camera"),
    script:
        "../workflow/scripts/verify_pair.py"


rule matching_summary:
    input:
        records=matching_summary_inputs,
    output:
        "results/{ds}/matching.parquet",
    log:
        "logs/{ds}/matching_summary.log",
    params:
        code=code_version("verification", "io", "schemas"),
    script:
        "../workflow/scripts/matching_summary.py"

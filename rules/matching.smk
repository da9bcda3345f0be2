# Per camera pair: tentative static matches (SIFT, learned) and their robust verification
# (RANSAC, MAGSAC++) with a reliability status. Logic in webcam3d.matching / .verification.
# Only pairs whose two cameras have images are matched; the summary lists the others with the
# status "no images (tracks only)".


wildcard_constraints:
    matcher="sift|learned",
    estimator="ransac|magsac",


rule match_pair:
    input:
        unpack(pair_backgrounds),
        unpack(pair_extra_frames),
    output:
        matches="results/{ds}/pairs/{pair}/matches_{matcher}.parquet",
        info="results/{ds}/pairs/{pair}/matches_{matcher}.json",
    log:
        "logs/{ds}/matching/{pair}_{matcher}.log",
    cache: True
    conda:
        "../envs/webcam3d.yaml"
    threads: 2
    resources:
        mem_mb=match_mem_mb,
    params:
        conf=matcher_conf,
        extra_frames=config["matching"]["extra_frames"],
        code=script_code("match_pair.py"),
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
    conda:
        "../envs/webcam3d.yaml"
    resources:
        mem_mb=MEM_MB["verify"],
    params:
        conf=config["verification"],
        code=script_code("verify_pair.py"),
    script:
        "../workflow/scripts/verify_pair.py"


rule matching_summary:
    input:
        records=matching_summary_inputs,
    output:
        "results/{ds}/matching.parquet",
    log:
        "logs/{ds}/matching_summary.log",
    conda:
        "../envs/webcam3d.yaml"
    params:
        without_images=pairs_without_images_of_dataset,
        code=script_code("matching_summary.py"),
    script:
        "../workflow/scripts/matching_summary.py"

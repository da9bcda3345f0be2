# Per dataset: one factor-graph reconstruction per variant {init}-{estimator}-{setting}, and the
# recommended one. Logic in webcam3d.recon; ground-truth errors from webcam3d.evaluation.


wildcard_constraints:
    variant="(single|two)-(ransac|magsac)-(SO|DO|SD_un|SD_sc)",


rule reconstruct_variant:
    input:
        unpack(recon_inputs),
    output:
        directory("results/{ds}/variants/{variant}"),
    log:
        "logs/{ds}/reconstruction/{variant}.log",
    cache: True
    conda:
        "../envs/webcam3d.yaml"
    resources:
        mem_mb=MEM_MB["reconstruction"],
    params:
        conf=config["reconstruction"],
        entry=dataset_entry,
        ds_dir="results/{ds}",
        variant="{variant}",  # part of the cache key: variants share inputs and the other params
        code=script_code("reconstruct_variant.py"),
    script:
        "../workflow/scripts/reconstruct_variant.py"


rule recommended_reconstruction:
    input:
        variants=recon_variants,
    output:
        directory("results/{ds}/reconstruction"),
    log:
        "logs/{ds}/reconstruction/recommended.log",
    conda:
        "../envs/webcam3d.yaml"
    params:
        code=script_code("recommended_reconstruction.py"),
    script:
        "../workflow/scripts/recommended_reconstruction.py"

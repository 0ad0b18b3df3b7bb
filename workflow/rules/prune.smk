# Constructed configurations: prune the m weakest contacts of every 'jammed' state (docs/physics.md §4).


rule prune:
    """The constructed configurations of every jammed run of a shear-jam batch (one folder)."""
    input:
        jam="results/{scene}/runs/jam/{ens}/seeds{batch}",
        src=src("prune"),
    output: directory("results/{scene}/prune/{ens}/seeds{batch}")
    params: pr=lambda wc: scene_cfg(wc)["prune"]
    log: "results/{scene}/logs/prune/{ens}/seeds{batch}.log"
    benchmark: "results/{scene}/benchmarks/prune/{ens}/seeds{batch}.tsv"  # CPU s and max RSS of the job, measured by Snakemake
    threads: 1
    resources:
        mem_mb=2000,
        runtime=30,
    conda: ENV
    shell:
        "jamflow workflow prune-batch --batch {input.jam:q} --dir {output:q} --m-dense {params.pr[m_dense]} "
        "--n-log {params.pr[n_log]} --delta-z-max {params.pr[delta_z_max]} --singular-tol {params.pr[singular_tol]} "
        "> {log:q} 2>&1"

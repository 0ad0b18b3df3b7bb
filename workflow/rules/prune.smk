# Constructed configurations: prune the m weakest contacts of every 'jammed' state (docs/physics.md §4).


rule prune:
    """The constructed configurations of every jammed run of a shear-jam batch (one folder)."""
    input:
        jam=R + "/runs/jam/{ens}/seeds{batch}",
        src=src("prune"),
    output: directory(R + "/prune/{ens}/seeds{batch}")
    params: pr=lambda wc: scene_cfg(wc)["prune"]
    log: R + "/logs/prune/{ens}/seeds{batch}.log"
    benchmark: R + "/benchmarks/prune/{ens}/seeds{batch}.tsv"  # CPU s and max RSS of the job, measured by Snakemake
    threads: 1
    resources:
        mem_mb=2000,
        runtime=30,
    shell:
        NUMBA_ENV + "{JF} workflow prune-batch --batch {input.jam:q} --dir {output:q} --m-dense {params.pr[m_dense]} "
        "--n-log {params.pr[n_log]} --delta-z-max {params.pr[delta_z_max]} --singular-tol {params.pr[singular_tol]} "
        "> {log:q} 2>&1"

# Constructed configurations: prune the m weakest contacts of every 'jammed' state (docs/physics.md §4).


rule prune:
    input:
        h5=R + "/runs/jam/{ens}/seed{seed}.h5",
        src=src("prune"),
    output: R + "/prune/{ens}/seed{seed}.csv"
    params: pr=lambda wc: scene_cfg(wc)["prune"]
    log: R + "/logs/prune/{ens}/seed{seed}.log"
    benchmark: R + "/benchmarks/prune/{ens}/seed{seed}.tsv"  # CPU s and max RSS of the job, measured by Snakemake
    threads: 1
    resources:
        mem_mb=2000,
        runtime=30,
    shell:
        NUMBA_ENV + "{JF} prune {input.h5:q} --out {output:q} --m-dense {params.pr[m_dense]} "
        "--n-log {params.pr[n_log]} --delta-z-max {params.pr[delta_z_max]} > {log:q} 2>&1"

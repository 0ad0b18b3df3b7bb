# Full spectra of N, only where Fig. 2 needs them (constructed configurations at a few delta z,
# and flow snapshots). Nothing else depends on these rules.


rule spectra_constructed:
    """Full spectra of the constructed configurations nearest to spectra.delta_z, for every
    jammed run of a shear-jam batch (one folder: seed<s>.csv and seed<s>.h5)."""
    input:
        jam=R + "/runs/jam/{ens}/seeds{batch}",
        src=src("spectra"),
    output: directory(R + "/spectra/constructed/{ens}/seeds{batch}")
    params:
        dz=lambda wc: ",".join(str(v) for v in scene_cfg(wc)["spectra"]["delta_z"]),
        pr=lambda wc: scene_cfg(wc)["prune"],
    log: R + "/logs/spectra/constructed/{ens}/seeds{batch}.log"
    benchmark: R + "/benchmarks/spectra/constructed/{ens}/seeds{batch}.tsv"  # CPU s and max RSS of the job, measured by Snakemake
    threads: 1
    resources:
        mem_mb=4000,
        runtime=60,
    shell:
        NUMBA_ENV + "{JF} workflow prune-batch --batch {input.jam:q} --dir {output:q} --spectra "
        "--spectra-delta-z {params.dz} --singular-tol {params.pr[singular_tol]} > {log:q} 2>&1"


rule spectra_flow:
    input:
        h5=R + "/runs/flow/{ens}/seed{seed}.h5",
        outcome=R + "/runs/flow/{ens}/seed{seed}.json",
        src=src("spectra"),
    output:
        table=R + "/spectra/flow/{ens}/seed{seed}.csv",
        spectra=R + "/spectra/flow/{ens}/seed{seed}.h5",
    log: R + "/logs/spectra/flow/{ens}/seed{seed}.log"
    benchmark: R + "/benchmarks/spectra/flow/{ens}/seed{seed}.tsv"  # CPU s and max RSS of the job, measured by Snakemake
    threads: 1
    resources:
        mem_mb=4000,
        runtime=60,
    shell:
        NUMBA_ENV + "{JF} workflow if-ok --outcome {input.outcome:q} "
        "flow-analysis {input.h5:q} --spectra-every 1 --out {output.table:q} "
        "--spectra-out {output.spectra:q} > {log:q} 2>&1"

# Full spectra of N, only where Fig. 2 needs them (constructed configurations at a few delta z,
# and flow snapshots). Nothing else depends on these rules.


rule spectra_constructed:
    """Full spectra of the constructed configurations nearest to spectra.delta_z, for every
    jammed run of a shear-jam batch (one folder: seed<s>.csv and seed<s>.h5)."""
    input:
        jam="results/{scene}/runs/jam/{ens}/seeds{batch}",
        src=src("spectra"),
    output: directory("results/{scene}/spectra/constructed/{ens}/seeds{batch}")
    params:
        dz=lambda wc: ",".join(str(v) for v in scene_cfg(wc)["spectra"]["delta_z"]),
        pr=lambda wc: scene_cfg(wc)["prune"],
    log: "results/{scene}/logs/spectra/constructed/{ens}/seeds{batch}.log"
    benchmark: "results/{scene}/benchmarks/spectra/constructed/{ens}/seeds{batch}.tsv"  # CPU s and max RSS of the job, measured by Snakemake
    threads: 1
    resources:
        mem_mb=4000,
        runtime=60,
    conda: ENV
    shell:
        "jamflow workflow prune-batch --batch {input.jam:q} --dir {output:q} --spectra "
        "--spectra-delta-z {params.dz} --singular-tol {params.pr[singular_tol]} > {log:q} 2>&1"


rule spectra_flow:
    input:
        h5="results/{scene}/runs/flow/{ens}/seed{seed}.h5",
        outcome="results/{scene}/runs/flow/{ens}/seed{seed}.json",
        src=src("spectra"),
    output:
        table="results/{scene}/spectra/flow/{ens}/seed{seed}.csv",
        spectra="results/{scene}/spectra/flow/{ens}/seed{seed}.h5",
    log: "results/{scene}/logs/spectra/flow/{ens}/seed{seed}.log"
    benchmark: "results/{scene}/benchmarks/spectra/flow/{ens}/seed{seed}.tsv"  # CPU s and max RSS of the job, measured by Snakemake
    threads: 1
    resources:
        mem_mb=4000,
        runtime=60,
    conda: ENV
    shell:
        "jamflow workflow if-ok --outcome {input.outcome:q} "
        "flow-analysis {input.h5:q} --spectra-every 1 --out {output.table:q} "
        "--spectra-out {output.spectra:q} > {log:q} 2>&1"

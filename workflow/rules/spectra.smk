# Full spectra of N, only where Fig. 2 needs them (constructed configurations at a few delta z,
# and flow snapshots). Nothing else depends on these rules.


rule spectra_constructed:
    input:
        h5=R + "/runs/jam/{ens}/seed{seed}.h5",
        src=src("spectra"),
    output:
        table=R + "/spectra/constructed/{ens}/seed{seed}.csv",
        spectra=R + "/spectra/constructed/{ens}/seed{seed}.h5",
    params: dz=lambda wc: ",".join(str(v) for v in scene_cfg(wc)["spectra"]["delta_z"])
    log: R + "/logs/spectra/constructed/{ens}/seed{seed}.log"
    benchmark: R + "/benchmarks/spectra/constructed/{ens}/seed{seed}.tsv"  # CPU s and max RSS of the job, measured by Snakemake
    threads: 1
    resources:
        mem_mb=4000,
        runtime=60,
    shell:
        NUMBA_ENV + "M=$({JF} workflow spectra-m {input.h5:q} --delta-z {params.dz}) && "
        "{JF} prune {input.h5:q} --m $M --spectra-m $M --out {output.table:q} --spectra-out {output.spectra:q} > {log:q} 2>&1"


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

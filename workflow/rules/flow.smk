# Steady flow below jamming, one run per (D, N, phi, seed), and its per-snapshot analysis.


rule flow_run:
    input:
        warm=ancient("results/{scene}/.numba_warm"),
        src=src("runs"),
    output:
        h5="results/{scene}/runs/flow/{ens}/seed{seed}.h5",
        outcome="results/{scene}/runs/flow/{ens}/seed{seed}.json",
    params:
        ens=ensemble_params,
        fl=lambda wc: scene_cfg(wc)["flow"],
        engine=engine_args,
    log: "results/{scene}/logs/flow/{ens}/seed{seed}.log"
    benchmark: "results/{scene}/benchmarks/flow/{ens}/seed{seed}.tsv"  # CPU s and max RSS of the job, measured by Snakemake
    threads: 1
    resources:
        mem_mb=2000,
        runtime=120,
    conda: ENV
    shell:
        "jamflow workflow run --outcome {output.outcome:q} flow --out {output.h5:q} "
        "--dim {params.ens[dim]} --n {params.ens[n]} --phi {params.ens[phi]} --seed {wildcards.seed} "
        "--transient {params.fl[transient]} --strain {params.fl[strain]} --sample-every {params.fl[sample_every]} "
        "{params.engine} > {log:q} 2>&1"


rule flow_analysis:
    """p, z, delta z, omega_min per snapshot (no full spectra: see spectra_flow)."""
    input:
        h5="results/{scene}/runs/flow/{ens}/seed{seed}.h5",
        outcome="results/{scene}/runs/flow/{ens}/seed{seed}.json",
        src=src("flow_analysis"),
    output: "results/{scene}/flow/{ens}/seed{seed}.csv"
    log: "results/{scene}/logs/flow_analysis/{ens}/seed{seed}.log"
    benchmark: "results/{scene}/benchmarks/flow_analysis/{ens}/seed{seed}.tsv"  # CPU s and max RSS of the job, measured by Snakemake
    threads: 1
    resources:
        mem_mb=2000,
        runtime=30,
    conda: ENV
    shell:
        "jamflow workflow if-ok --outcome {input.outcome:q} flow-analysis {input.h5:q} --out {output:q} > {log:q} 2>&1"

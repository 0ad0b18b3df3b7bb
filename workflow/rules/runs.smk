# Shear-to-jam runs, in batches of seeds of one (D, N, phi), and the checkpoint that reads their outcomes.


rule shear_jam:
    """Isotropic start, shear until a shear-jammed state (or max_strain), for each seed of a
    batch (shear_jam.runs_per_job seeds in one process: jamflow.pipeline.batches). A start that
    fails is recorded as outcome 'failed' (never silently dropped)."""
    input:
        warm=ancient("results/{scene}/.numba_warm"),
        src=src("runs"),
    output: runs=directory("results/{scene}/runs/jam/{ens}/seeds{batch}")
    params:
        ens=ensemble_params,
        seeds=lambda wc: ",".join(str(s) for s in batch_seeds(wc)),
        sj=lambda wc: scene_cfg(wc)["shear_jam"],
        engine=engine_args,
    log: "results/{scene}/logs/jam/{ens}/seeds{batch}.log"
    benchmark: "results/{scene}/benchmarks/jam/{ens}/seeds{batch}.tsv"  # CPU s and max RSS of the job, measured by Snakemake
    threads: 1
    resources:
        mem_mb=1000,
        runtime=lambda wc: 60 * len(batch_seeds(wc)),
    conda: ENV
    shell:
        "jamflow workflow jam-batch --dir {output.runs:q} --seeds {params.seeds} "
        "--dim {params.ens[dim]} --n {params.ens[n]} --phi {params.ens[phi]} "
        "--min-strain {params.sj[min_strain]} --max-strain {params.sj[max_strain]} {params.engine} > {log:q} 2>&1"


checkpoint outcomes:
    """Counts of jammed / jammed_early / unjammed / failed runs; gates everything downstream."""
    input:
        batches=batch_dirs("runs/jam", jam_runs),
        config=config_file("runs"),
    output: csv="results/{scene}/tables/outcomes.csv"
    params: runs=batch_files("runs/jam", jam_runs, ".json")
    log: "results/{scene}/logs/outcomes.log"
    localrule: True
    conda: ENV
    shell: "jamflow workflow outcomes {params.runs} --config {input.config:q} --out {output.csv:q} > {log:q} 2>&1"


rule jamming_strains:
    """Per (D, N, phi): fractions jammed before min_strain, after it, not by max_strain, failed,
    and the jamming strains (the tool for choosing a scene's phi)."""
    input:
        outcomes="results/{scene}/tables/outcomes.csv",
        config=config_file("runs"),
        src=src("jamming_strains"),
    output:
        csv=report("results/{scene}/tables/jamming_strains.csv", caption="../report/jamming_strains_table.rst", category="Tables"),
        md="results/{scene}/tables/jamming_strains.md",
    log: "results/{scene}/logs/jamming_strains.log"
    localrule: True
    conda: ENV
    shell:
        "jamflow workflow jamming-strains --outcomes {input.outcomes:q} --config {input.config:q} "
        "--csv {output.csv:q} --md {output.md:q} > {log:q} 2>&1"

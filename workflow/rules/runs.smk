# Shear-to-jam runs, in batches of seeds of one (D, N, phi), and the checkpoint that reads their outcomes.


rule shear_jam:
    """Isotropic start, shear until a shear-jammed state (or max_strain), for each seed of a
    batch (shear_jam.runs_per_job seeds in one process: jamflow.pipeline.batches). A start that
    fails is recorded as outcome 'failed' (never silently dropped)."""
    input:
        warm=ancient(R + "/.numba_warm"),
        src=src("runs"),
    output: runs=directory(R + "/runs/jam/{ens}/seeds{batch}")
    params:
        ens=ensemble_params,
        seeds=lambda wc: ",".join(str(s) for s in batch_seeds(wc)),
        sj=lambda wc: scene_cfg(wc)["shear_jam"],
        engine=engine_args,
    log: R + "/logs/jam/{ens}/seeds{batch}.log"
    benchmark: R + "/benchmarks/jam/{ens}/seeds{batch}.tsv"  # CPU s and max RSS of the job, measured by Snakemake
    threads: 1
    resources:
        mem_mb=1000,
        runtime=lambda wc: 60 * len(batch_seeds(wc)),
    shell:
        NUMBA_ENV + "{JF} workflow jam-batch --dir {output.runs:q} --seeds {params.seeds} "
        "--dim {params.ens[dim]} --n {params.ens[n]} --phi {params.ens[phi]} "
        "--min-strain {params.sj[min_strain]} --max-strain {params.sj[max_strain]} {params.engine} > {log:q} 2>&1"


checkpoint outcomes:
    """Counts of jammed / jammed_early / unjammed / failed runs; gates everything downstream."""
    input:
        batches=batch_dirs("runs/jam", jam_runs),
        config=R + "/config.json",
    output: csv=R + "/tables/outcomes.csv"
    params: runs=batch_files("runs/jam", jam_runs, ".json")
    localrule: True
    shell: "{JF} workflow outcomes {params.runs} --config {input.config:q} --out {output.csv:q}"


rule jamming_strains:
    """Per (D, N, phi): fractions jammed before min_strain, after it, not by max_strain, failed,
    and the jamming strains (the tool for choosing a scene's phi)."""
    input:
        outcomes=R + "/tables/outcomes.csv",
        config=R + "/config.json",
        src=src("jamming_strains"),
    output:
        csv=report(R + "/tables/jamming_strains.csv", caption="../report/jamming_strains_table.rst", category="Tables"),
        md=R + "/tables/jamming_strains.md",
    log: R + "/logs/jamming_strains.log"
    localrule: True
    shell:
        "{JF} workflow jamming-strains --outcomes {input.outcomes:q} --config {input.config:q} "
        "--csv {output.csv:q} --md {output.md:q} > {log:q} 2>&1"

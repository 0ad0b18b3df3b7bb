# Aggregation tables (CSV with a '# key: value' provenance header) and fits.

AGG = "jamflow workflow aggregate {params.what} --config {input.config:q} --out {output:q} --inputs {input.parts:q} > {log:q} 2>&1"
# inputs that are files inside batch folders: the folders are the rule's inputs, the files its params
AGG_IN_BATCHES = AGG.replace("{input.parts:q}", "{params.files}")


rule agg_constructed:
    input:
        batches=batch_dirs("prune", pruned_runs),
        config=config_file("runs"),
        src=src("aggregate"),
    output: "results/{scene}/tables/constructed.csv"
    params: what="constructed", files=batch_files("prune", pruned_runs, ".csv")
    log: "results/{scene}/logs/agg_constructed.log"
    conda: ENV
    shell: AGG_IN_BATCHES


rule agg_flow:
    input:
        parts=per_flow("results/{scene}/flow/{ens}/seed{seed}.csv"),
        config=config_file("runs"),
        src=src("aggregate"),
    output: "results/{scene}/tables/flow.csv"
    params: what="flow"
    log: "results/{scene}/logs/agg_flow.log"
    conda: ENV
    shell: AGG


rule agg_jammed_forces:
    """P(f0~/<f0~>) per dimension, theta with bootstrap CI, -1/log fit, mu* statistics (Fig. 1b)."""
    input:
        batches=batch_dirs("runs/jam", jammed_runs),
        config=config_file("jammed_forces"),
        src=src("aggregate"),
    output:
        csv="results/{scene}/tables/jammed_forces.csv",
        json="results/{scene}/tables/jammed_forces.json",
    params: what="jammed-forces", files=batch_files("runs/jam", jammed_runs, ".h5")
    log: "results/{scene}/logs/agg_jammed_forces.log"
    conda: ENV
    shell: AGG_IN_BATCHES.replace("{output:q}", "{output.csv:q}")


rule agg_flow_forces:
    """P(f/p) per pressure bin, f*, best collapse f/(p dz^kappa), chi (Fig. 4)."""
    input:
        parts=per_flow("results/{scene}/runs/flow/{ens}/seed{seed}.h5"),
        table="results/{scene}/tables/flow.csv",
        config=config_file("flow_forces"),
        src=src("aggregate"),
    output:
        csv="results/{scene}/tables/flow_forces.csv",
        json="results/{scene}/tables/flow_forces.json",
    params: what="flow-forces"
    log: "results/{scene}/logs/agg_flow_forces.log"
    conda: ENV
    shell: AGG.replace("{output:q}", "{output.csv:q}") + " --table {input.table:q}"


rule agg_dos:
    """D(omega) per pressure bin, omega p^delta, plateau onsets omega* and delta (Fig. 2)."""
    input:
        parts=lambda wc: (batch_dirs("spectra/constructed", pruned_runs)(wc)
                          if wc.kind == "constructed" else per_flow("results/{scene}/spectra/flow/{ens}/seed{seed}.h5")(wc)),
        config=config_file("dos"),
        src=src("aggregate"),
    output:
        csv="results/{scene}/tables/dos_{kind}.csv",
        json="results/{scene}/tables/dos_{kind}.json",
    wildcard_constraints: kind="constructed|flow"
    params:
        what="dos",
        files=lambda wc, input: (batch_files("spectra/constructed", pruned_runs, ".h5")(wc) if wc.kind == "constructed"
                                 else quoted(input.parts)),
    log: "results/{scene}/logs/agg_dos_{kind}.log"
    conda: ENV
    shell: AGG_IN_BATCHES.replace("{output:q}", "{output.csv:q}")


rule fits:
    """Power-law fits of Fig. 3 / Table 1 (constructed and flow), bootstrap over states / runs."""
    input:
        constructed="results/{scene}/tables/constructed.csv",
        flow="results/{scene}/tables/flow.csv",
        config=config_file("fits"),
        src=src("aggregate"),
    output: "results/{scene}/tables/fits.json"
    log: "results/{scene}/logs/fits.log"
    conda: ENV
    shell: "jamflow workflow fits --constructed {input.constructed:q} --flow {input.flow:q} --config {input.config:q} --out {output:q} > {log:q} 2>&1"

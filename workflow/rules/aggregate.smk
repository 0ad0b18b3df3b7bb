# Aggregation tables (CSV with a '# key: value' provenance header) and fits.

AGG = NUMBA_ENV + "{JF} workflow aggregate {params.what} --config {input.config:q} --out {output:q} --inputs {input.parts:q} > {log:q} 2>&1"
# inputs that are files inside batch folders: the folders are the rule's inputs, the files its params
AGG_IN_BATCHES = AGG.replace("{input.parts:q}", "{params.files}")


def _agg(what):
    return {"what": what}


rule agg_constructed:
    input:
        batches=batch_dirs("prune", pruned_runs),
        config=R + "/config.json",
        src=src("aggregate"),
    output: R + "/tables/constructed.csv"
    params: **_agg("constructed"), files=batch_files("prune", pruned_runs, ".csv")
    log: R + "/logs/agg_constructed.log"
    shell: AGG_IN_BATCHES


rule agg_flow:
    input:
        parts=per_flow("results/{scene}/flow/{ens}/seed{seed}.csv"),
        config=R + "/config.json",
        src=src("aggregate"),
    output: R + "/tables/flow.csv"
    params: **_agg("flow")
    log: R + "/logs/agg_flow.log"
    shell: AGG


rule agg_jammed_forces:
    """P(f0~/<f0~>) per dimension, theta with bootstrap CI, -1/log fit, mu* statistics (Fig. 1b)."""
    input:
        batches=batch_dirs("runs/jam", jammed_runs),
        config=R + "/config.json",
        src=src("aggregate"),
    output:
        csv=R + "/tables/jammed_forces.csv",
        json=R + "/tables/jammed_forces.json",
    params: **_agg("jammed-forces"), files=batch_files("runs/jam", jammed_runs, ".h5")
    log: R + "/logs/agg_jammed_forces.log"
    shell: AGG_IN_BATCHES.replace("{output:q}", "{output.csv:q}")


rule agg_flow_forces:
    """P(f/p) per pressure bin, f*, best collapse f/(p dz^kappa), chi (Fig. 4)."""
    input:
        parts=per_flow("results/{scene}/runs/flow/{ens}/seed{seed}.h5"),
        table=R + "/tables/flow.csv",
        config=R + "/config.json",
        src=src("aggregate"),
    output:
        csv=R + "/tables/flow_forces.csv",
        json=R + "/tables/flow_forces.json",
    params: **_agg("flow-forces")
    log: R + "/logs/agg_flow_forces.log"
    shell: AGG.replace("{output:q}", "{output.csv:q}") + " --table {input.table:q}"


rule agg_dos:
    """D(omega) per pressure bin, omega p^delta, plateau onsets omega* and delta (Fig. 2)."""
    input:
        parts=lambda wc: (batch_dirs("spectra/constructed", pruned_runs)(wc)
                          if wc.kind == "constructed" else per_flow("results/{scene}/spectra/flow/{ens}/seed{seed}.h5")(wc)),
        config=R + "/config.json",
        src=src("aggregate"),
    output:
        csv=R + "/tables/dos_{kind}.csv",
        json=R + "/tables/dos_{kind}.json",
    wildcard_constraints: kind="constructed|flow"
    params:
        what="dos",
        files=lambda wc, input: (batch_files("spectra/constructed", pruned_runs, ".h5")(wc) if wc.kind == "constructed"
                                 else quoted(input.parts)),
    log: R + "/logs/agg_dos_{kind}.log"
    shell: AGG_IN_BATCHES.replace("{output:q}", "{output.csv:q}")


rule fits:
    """Power-law fits of Fig. 3 / Table 1 (constructed and flow), bootstrap over states / runs."""
    input:
        constructed=R + "/tables/constructed.csv",
        flow=R + "/tables/flow.csv",
        config=R + "/config.json",
        src=src("aggregate"),
    output: R + "/tables/fits.json"
    log: R + "/logs/fits.log"
    shell: "{JF} workflow fits --constructed {input.constructed:q} --flow {input.flow:q} --config {input.config:q} --out {output:q} > {log:q} 2>&1"

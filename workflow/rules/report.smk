# summary.json: counts of outcomes, mu*, fit windows, run times, provenance.


rule summary:
    input:
        outcomes="results/{scene}/tables/outcomes.csv",
        jammed="results/{scene}/tables/jammed_forces.json",
        fits="results/{scene}/tables/fits.json",
        flow_forces="results/{scene}/tables/flow_forces.json",
        dos=expand("results/{scene}/tables/dos_{kind}.json", kind=["constructed", "flow"], allow_missing=True),
        flow_runs=per_flow("results/{scene}/runs/flow/{ens}/seed{seed}.json"),
        config="results/{scene}/config.json",
        src=src("aggregate"),
    output: report("results/{scene}/summary.json", caption="../report/summary.rst", category="Summary")
    log: "results/{scene}/logs/summary.log"
    localrule: True
    conda: ENV
    shell:
        "jamflow workflow summary --outcomes {input.outcomes:q} --jammed {input.jammed:q} --fits {input.fits:q} "
        "--flow-forces {input.flow_forces:q} --dos {input.dos:q} --flow-runs {input.flow_runs:q} "
        "--config {input.config:q} --out {output:q} > {log:q} 2>&1"

# summary.json: counts of outcomes, mu*, fit windows, run times, provenance.


rule summary:
    input:
        outcomes=R + "/tables/outcomes.csv",
        jammed=R + "/tables/jammed_forces.json",
        fits=R + "/tables/fits.json",
        flow_forces=R + "/tables/flow_forces.json",
        dos=expand(R + "/tables/dos_{kind}.json", kind=["constructed", "flow"], allow_missing=True),
        flow_runs=per_flow("results/{scene}/runs/flow/{ens}/seed{seed}.json"),
        config=R + "/config.json",
        src=src("aggregate"),
    output: report(R + "/summary.json", caption="../report/summary.rst", category="Summary")
    log: R + "/logs/summary.log"
    localrule: True
    shell:
        "{JF} workflow summary --outcomes {input.outcomes:q} --jammed {input.jammed:q} --fits {input.fits:q} "
        "--flow-forces {input.flow_forces:q} --dos {input.dos:q} --flow-runs {input.flow_runs:q} "
        "--config {input.config:q} --out {output:q} > {log:q} 2>&1"

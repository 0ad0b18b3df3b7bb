# Table 1: measured theta and exponents (95 % CIs) next to the paper's values.


rule table1:
    input:
        fits="results/{scene}/tables/fits.json",
        jammed="results/{scene}/tables/jammed_forces.json",
        flow_forces="results/{scene}/tables/flow_forces.json",
        dos=expand("results/{scene}/tables/dos_{kind}.json", kind=["constructed", "flow"], allow_missing=True),
        config=config_file("runs"),
        src=src("aggregate"),
    output:
        csv=report("results/{scene}/table1.csv", caption="../report/table1.rst", category="Table 1"),
        md="results/{scene}/table1.md",
        tex="results/{scene}/table1.tex",
    log: "results/{scene}/logs/table1.log"
    localrule: True
    conda: ENV
    shell:
        "jamflow workflow table1 --fits {input.fits:q} --jammed {input.jammed:q} --flow-forces {input.flow_forces:q} "
        "--dos {input.dos:q} --config {input.config:q} --csv {output.csv:q} --md {output.md:q} --tex {output.tex:q} "
        "> {log:q} 2>&1"


rule finite_size:
    """Each measured quantity per system size (D, N) with its 95 % interval, beside the paper's value."""
    input:
        fits="results/{scene}/tables/fits.json",
        jammed="results/{scene}/tables/jammed_forces.json",
        config=config_file("runs"),
        src=src("finite_size"),
    output:
        csv=report("results/{scene}/finite_size.csv", caption="../report/finite_size.rst", category="Table 1"),
        md="results/{scene}/finite_size.md",
    log: "results/{scene}/logs/finite_size.log"
    localrule: True
    conda: ENV
    shell:
        "jamflow workflow finite-size --fits {input.fits:q} --jammed {input.jammed:q} --config {input.config:q} "
        "--csv {output.csv:q} --md {output.md:q} > {log:q} 2>&1"

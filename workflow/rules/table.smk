# Table 1: measured theta and exponents (95 % CIs) next to the paper's values.


rule table1:
    input:
        fits=R + "/tables/fits.json",
        jammed=R + "/tables/jammed_forces.json",
        flow_forces=R + "/tables/flow_forces.json",
        dos=[R + f"/tables/dos_{kind}.json" for kind in ("constructed", "flow")],
        config=R + "/config.json",
        src=src("aggregate"),
    output:
        csv=report(R + "/table1.csv", caption="../report/table1.rst", category="Table 1"),
        md=R + "/table1.md",
        tex=R + "/table1.tex",
    log: R + "/logs/table1.log"
    localrule: True
    shell:
        "{JF} workflow table1 --fits {input.fits:q} --jammed {input.jammed:q} --flow-forces {input.flow_forces:q} "
        "--dos {input.dos:q} --config {input.config:q} --csv {output.csv:q} --md {output.md:q} --tex {output.tex:q} "
        "> {log:q} 2>&1"


rule finite_size:
    """Each measured quantity per system size (D, N) with its 95 % interval, beside the paper's value."""
    input:
        fits=R + "/tables/fits.json",
        jammed=R + "/tables/jammed_forces.json",
        config=R + "/config.json",
        src=src("finite_size"),
    output:
        csv=report(R + "/finite_size.csv", caption="../report/finite_size.rst", category="Table 1"),
        md=R + "/finite_size.md",
    log: R + "/logs/finite_size.log"
    localrule: True
    shell:
        "{JF} workflow finite-size --fits {input.fits:q} --jammed {input.jammed:q} --config {input.config:q} "
        "--csv {output.csv:q} --md {output.md:q} > {log:q} 2>&1"

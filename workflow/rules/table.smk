# Table 1: measured theta and exponents (95 % CIs) next to the paper's values.


rule table1:
    input:
        fits=R + "/tables/fits.json",
        jammed=R + "/tables/jammed_forces.json",
        flow_forces=R + "/tables/flow_forces.json",
        config=R + "/config.json",
        src=src("aggregate"),
    output:
        csv=report(R + "/table1.csv", caption="../report/table1.rst", category="Table 1"),
        md=R + "/table1.md",
        tex=R + "/table1.tex",
    log: R + "/logs/table1.log"
    localrule: True
    shell:
        "{JF} workflow table1 --fits {input.fits} --jammed {input.jammed} --flow-forces {input.flow_forces} "
        "--config {input.config} --csv {output.csv} --md {output.md} --tex {output.tex} > {log} 2>&1"

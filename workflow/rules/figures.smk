# One rule per figure (docs/physics.md §6). Each names only the tables it draws, so e.g.
# `snakemake results/<scene>/fig3.pdf` runs no spectrum.

FIG = ("jamflow workflow figure %s --config {input.config:q} --pdf {output.pdf:q} --png {output.png:q} "
       "--in {params.named} > {log:q} 2>&1")


rule fig1:
    input:
        snapshot_batch=lambda wc: [batch_dir(wc.scene, "runs/jam", run) for run in [snapshot_run(wc)] if run],
        pdf_table="results/{scene}/tables/jammed_forces.csv",
        stats="results/{scene}/tables/jammed_forces.json",
        config=config_file("runs"),
        src=src("figures"),
    output:
        pdf=report("results/{scene}/fig1.pdf", caption="../report/fig1.rst", category="Figures"),
        png="results/{scene}/fig1.png",
    params: named=snapshot_named
    log: "results/{scene}/logs/fig1.log"
    localrule: True
    conda: ENV
    shell: FIG % "fig1"


rule fig2:
    input:
        dos_constructed="results/{scene}/tables/dos_constructed.csv",
        dos_flow="results/{scene}/tables/dos_flow.csv",
        onsets_constructed="results/{scene}/tables/dos_constructed.json",
        onsets_flow="results/{scene}/tables/dos_flow.json",
        config=config_file("runs"),
        src=src("figures"),
    output:
        pdf=report("results/{scene}/fig2.pdf", caption="../report/fig2.rst", category="Figures"),
        png="results/{scene}/fig2.png",
    params: named=named("dos_constructed", "dos_flow", "onsets_constructed", "onsets_flow")
    log: "results/{scene}/logs/fig2.log"
    localrule: True
    conda: ENV
    shell: FIG % "fig2"


rule fig3:
    input:
        constructed="results/{scene}/tables/constructed.csv",
        flow="results/{scene}/tables/flow.csv",
        fits="results/{scene}/tables/fits.json",
        config=config_file("runs"),
        src=src("figures"),
    output:
        pdf=report("results/{scene}/fig3.pdf", caption="../report/fig3.rst", category="Figures"),
        png="results/{scene}/fig3.png",
    params: named=named("constructed", "flow", "fits")
    log: "results/{scene}/logs/fig3.log"
    localrule: True
    conda: ENV
    shell: FIG % "fig3"


rule fig4:
    input:
        pdfs="results/{scene}/tables/flow_forces.csv",
        stats="results/{scene}/tables/flow_forces.json",
        config=config_file("runs"),
        src=src("figures"),
    output:
        pdf=report("results/{scene}/fig4.pdf", caption="../report/fig4.rst", category="Figures"),
        png="results/{scene}/fig4.png",
    params: named=named("pdfs", "stats")
    log: "results/{scene}/logs/fig4.log"
    localrule: True
    conda: ENV
    shell: FIG % "fig4"


rule fig_jamming_strains:
    """Outcome fractions and the jamming-strain distribution of the shear-jam runs."""
    input:
        table="results/{scene}/tables/jamming_strains.csv",
        config=config_file("runs"),
        src=src("figures"),
    output:
        pdf=report("results/{scene}/jamming_strains.pdf", caption="../report/jamming_strains.rst", category="Figures"),
        png="results/{scene}/jamming_strains.png",
    params: named=named("table")
    log: "results/{scene}/logs/fig_jamming_strains.log"
    localrule: True
    conda: ENV
    shell: FIG % "jamming_strains"


rule fig_finite_size:
    """Each quantity of the finite-size table against 1/N, with the paper's N = 1000 value."""
    input:
        table="results/{scene}/finite_size.csv",
        config=config_file("runs"),
        src=src("figures"),
    output:
        pdf=report("results/{scene}/finite_size.pdf", caption="../report/finite_size.rst", category="Figures"),
        png="results/{scene}/finite_size.png",
    params: named=named("table")
    log: "results/{scene}/logs/fig_finite_size.log"
    localrule: True
    conda: ENV
    shell: FIG % "finite_size"

# One rule per figure (docs/physics.md §6). Each names only the tables it draws, so e.g.
# `snakemake results/<scene>/fig3.pdf` runs no spectrum.

FIG = ("{JF} workflow figure {rule} --config {input.config:q} --pdf {output.pdf:q} --png {output.png:q} "
       "--in {params.named} > {log:q} 2>&1")


def named(*keys):
    """params: 'key=path ...' for the named inputs of a figure rule."""
    return lambda wc, input: " ".join(shlex.quote(f"{k}={input[k]}") for k in keys)


def snapshot_run(wc):
    """Fig. 1a: the first jammed run of the snapshot dimension (else the first jammed run), or None."""
    runs = jammed_runs(wc)
    dim = scene_cfg(wc).get("snapshot", {}).get("dim", 2)
    pick = [r for r in runs if r["dim"] == dim] or runs
    return pick[0] if pick else None


def snapshot_named(wc, input):
    """params of fig1: its named tables and the snapshot's state file (inside input.snapshot_batch)."""
    run = snapshot_run(wc)
    snapshot = shlex.quote("snapshot=" + batch_file(wc.scene, "runs/jam", run, ".h5")) if run else "snapshot="
    return named("pdf_table", "stats")(wc, input) + " " + snapshot


rule fig1:
    input:
        snapshot_batch=lambda wc: [batch_dir(wc.scene, "runs/jam", run) for run in [snapshot_run(wc)] if run],
        pdf_table=R + "/tables/jammed_forces.csv",
        stats=R + "/tables/jammed_forces.json",
        config=R + "/config.json",
        src=src("figures"),
    output:
        pdf=report(R + "/fig1.pdf", caption="../report/fig1.rst", category="Figures"),
        png=R + "/fig1.png",
    params: named=snapshot_named
    log: R + "/logs/fig1.log"
    localrule: True
    shell: FIG


rule fig2:
    input:
        dos_constructed=R + "/tables/dos_constructed.csv",
        dos_flow=R + "/tables/dos_flow.csv",
        onsets_constructed=R + "/tables/dos_constructed.json",
        onsets_flow=R + "/tables/dos_flow.json",
        config=R + "/config.json",
        src=src("figures"),
    output:
        pdf=report(R + "/fig2.pdf", caption="../report/fig2.rst", category="Figures"),
        png=R + "/fig2.png",
    params: named=named("dos_constructed", "dos_flow", "onsets_constructed", "onsets_flow")
    log: R + "/logs/fig2.log"
    localrule: True
    shell: FIG


rule fig3:
    input:
        constructed=R + "/tables/constructed.csv",
        flow=R + "/tables/flow.csv",
        fits=R + "/tables/fits.json",
        config=R + "/config.json",
        src=src("figures"),
    output:
        pdf=report(R + "/fig3.pdf", caption="../report/fig3.rst", category="Figures"),
        png=R + "/fig3.png",
    params: named=named("constructed", "flow", "fits")
    log: R + "/logs/fig3.log"
    localrule: True
    shell: FIG


rule fig4:
    input:
        pdfs=R + "/tables/flow_forces.csv",
        stats=R + "/tables/flow_forces.json",
        config=R + "/config.json",
        src=src("figures"),
    output:
        pdf=report(R + "/fig4.pdf", caption="../report/fig4.rst", category="Figures"),
        png=R + "/fig4.png",
    params: named=named("pdfs", "stats")
    log: R + "/logs/fig4.log"
    localrule: True
    shell: FIG


rule fig_jamming_strains:
    """Outcome fractions and the jamming-strain distribution of the shear-jam runs."""
    input:
        table=R + "/tables/jamming_strains.csv",
        config=R + "/config.json",
        src=src("figures"),
    output:
        pdf=report(R + "/jamming_strains.pdf", caption="../report/jamming_strains.rst", category="Figures"),
        png=R + "/jamming_strains.png",
    params: named=named("table")
    log: R + "/logs/fig_jamming_strains.log"
    localrule: True
    shell: FIG.replace("{rule}", "jamming_strains")


rule fig_finite_size:
    """Each quantity of the finite-size table against 1/N, with the paper's N = 1000 value."""
    input:
        table=R + "/finite_size.csv",
        config=R + "/config.json",
        src=src("figures"),
    output:
        pdf=report(R + "/finite_size.pdf", caption="../report/finite_size.rst", category="Figures"),
        png=R + "/finite_size.png",
    params: named=named("table")
    log: R + "/logs/fig_finite_size.log"
    localrule: True
    shell: FIG.replace("{rule}", "finite_size")

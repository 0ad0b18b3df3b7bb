# Benchmarks: run time against error (`snakemake --cores 2 benchmarks`; not part of `all`).
# Config: config/benchmarks.yaml (or $JAMFLOW_BENCHMARKS_CONFIG), validated by jamflow.bench.cli.
# The statistics part reads the aggregated tables of the scene named by `scene` (default: default).
# Measuring rules write CSV tables; `bench_report_*` rules draw Markdown and figures from them, so a
# figure is redrawn without rerunning a timed benchmark. A measuring rule reruns when its config
# section (params) or the engine / benchmarking sources change. Timed rules claim every core
# (threads: 2) so that no other job of this workflow runs beside them, and pin numba / BLAS to one
# thread; the machine may still be shared: every time is a minimum over repeats.
BJF = f"jamflow bench --config {shlex.quote(BENCH_CONFIG)}"
ONE_THREAD = "export NUMBA_NUM_THREADS=1 OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1; "
MEASURE_SRC = src_files("bench_measure")
REPORT_SRC = src_files("bench_report")

# Numerical-stress / precision tables of workflow/rules/stress.smk (another part of issue #6),
# listed in the `benchmarks` target when that rule file exists.
PRECISION = ([f"{BENCH}/precision.csv", f"{BENCH}/precision.md"]
             if (ROOT / "workflow" / "rules" / "stress.smk").exists() else [])


rule bench_accuracy:
    """Engine error (flow p, mu, z; jamming strain, mu*) against CPU time over step cap and gap_tol."""
    input: src=MEASURE_SRC
    output: csv=f"{BENCH}/accuracy.csv", runs=f"{BENCH}/accuracy.runs.csv"
    params: section=section("accuracy")
    log: f"{BENCH}/logs/accuracy.log"
    threads: 2
    conda: ENV
    shell: f"{ONE_THREAD}{BJF} accuracy --out {BENCH}/accuracy > {{log:q}} 2>&1"


rule bench_solver:
    """EngineConfig(reuse_factor=False) against True: same trajectory, events, speed-up."""
    input: src=MEASURE_SRC
    output: f"{BENCH}/solver.csv"
    params: section=section("solver")
    log: f"{BENCH}/logs/solver.log"
    threads: 2
    conda: ENV
    shell: f"{ONE_THREAD}{BJF} solver --out {BENCH}/solver > {{log:q}} 2>&1"


rule bench_scaling_point:
    """Cost per event and per unit strain of one (D, N) flow window."""
    input: src=MEASURE_SRC
    output: f"{BENCH}/scaling/D{{dim}}_N{{n}}.csv"
    wildcard_constraints: dim="[23]", n=r"\d+"
    params: section=section("scaling")
    log: f"{BENCH}/logs/scaling/D{{dim}}_N{{n}}.log"
    threads: 2
    conda: ENV
    shell: f"{ONE_THREAD}{BJF} scaling-point --dim {{wildcards.dim}} --n {{wildcards.n}} --out {{output:q}} > {{log:q}} 2>&1"


rule bench_statistics:
    """CI width of each Table 1 exponent against the number of jammed states / flow runs of a scene."""
    input:
        scene_config="results/{scene}/config.json",
        constructed="results/{scene}/tables/constructed.csv",
        flow="results/{scene}/tables/flow.csv",
        jammed=batch_dirs("runs/jam", jammed_runs),
        src=sorted(set(MEASURE_SRC + src_files("aggregate"))),
    output:
        csv=f"{BENCH}/statistics_{{scene}}.csv",
        extrapolation=f"{BENCH}/statistics_{{scene}}.extrapolation.csv",
        subsets=f"{BENCH}/statistics_{{scene}}.subsets.csv",
    params: section=section("statistics"), jammed=batch_files("runs/jam", jammed_runs, ".h5")
    log: f"{BENCH}/logs/statistics_{{scene}}.log"
    conda: ENV
    shell:
        f"{ONE_THREAD}{BJF} statistics --scene-config {{input.scene_config:q}} --constructed {{input.constructed:q}} "
        f"--flow {{input.flow:q}} --jammed {{params.jammed}} --out {BENCH}/statistics_{{wildcards.scene}} > {{log:q}} 2>&1"


rule bench_report:
    """Markdown and figures of the accuracy, solver or statistics tables."""
    input:
        tables=lambda wc: ([f"{BENCH}/{wc.part}.csv", f"{BENCH}/{wc.part}.extrapolation.csv"]
                           if wc.part.startswith("statistics_") else [f"{BENCH}/{wc.part}.csv"]),
        src=REPORT_SRC,
    output: md=f"{BENCH}/{{part}}.md", pdf=f"{BENCH}/{{part}}.pdf", png=f"{BENCH}/{{part}}.png"
    wildcard_constraints: part=r"accuracy|solver|statistics_[A-Za-z0-9_-]+"
    params:
        kind=lambda wc: wc.part.split("_")[0],
        section=lambda wc: section(wc.part.split("_")[0])(wc),
    log: f"{BENCH}/logs/report_{{part}}.log"
    localrule: True
    conda: ENV
    shell: f"{BJF} report {{params.kind}} --in {{input.tables:q}} --out {BENCH}/{{wildcards.part}} > {{log:q}} 2>&1"


rule bench_scaling:
    """The scaling points as one table, growth exponents against N, Markdown and figure."""
    input: points=scaling_point_files, src=REPORT_SRC
    output: csv=f"{BENCH}/scaling.csv", exponents=f"{BENCH}/scaling.exponents.csv", fig=figures("scaling")
    params: section=section("scaling")
    log: f"{BENCH}/logs/scaling.log"
    localrule: True
    conda: ENV
    shell: f"{BJF} report scaling --in {{input.points:q}} --out {BENCH}/scaling > {{log:q}} 2>&1"


rule bench_estimators:
    """The estimators' bias and CI on synthetic draws of known answer (jamflow.bench.estimator_errors)."""
    input: src=src_files("bench_estimators")
    output: csv=f"{BENCH}/estimators.csv", md=f"{BENCH}/estimators.md"
    log: f"{BENCH}/logs/estimators.log"
    conda: ENV
    shell: f"{ONE_THREAD}{BJF} estimators --draws 20 --out {BENCH}/estimators > {{log:q}} 2>&1"


rule benchmarks:
    """results/benchmarks/: every table and figure, gathered in results/benchmarks/README.md."""
    input:
        md=[f"{BENCH}/{name}.md" for name in ("accuracy", "solver", f"statistics_{SCENE['scene']}", "scaling",
                                              "estimators")]
           + [p for p in PRECISION if p.endswith(".md")],
        rest=[f"{BENCH}/{name}.{ext}" for name in ("accuracy", "solver", f"statistics_{SCENE['scene']}", "scaling")
              for ext in ("csv", "pdf", "png")] + [p for p in PRECISION if p.endswith(".csv")],
    output: f"{BENCH}/README.md"
    log: f"{BENCH}/logs/index.log"
    localrule: True
    conda: ENV
    shell: f"{BJF} index --md {{input.md:q}} --out {{output:q}} > {{log:q}} 2>&1"

# Benchmarks: run time against error (`snakemake --cores 2 benchmarks`; not part of `all`).
# Config: config/benchmarks.yaml (or $JAMFLOW_BENCHMARKS_CONFIG), validated by jamflow.benchmark_cli.
# The statistics part reads the aggregated tables of the scene named by `scene` (default: default).
# Timed rules claim every core (threads: 2) so that no other job of this workflow runs beside them,
# and pin numba / BLAS to one thread; the machine may still be shared: times are min of repeats.
from jamflow import benchmark_cli as bcli

BENCH = "results/benchmarks"
BJF = f"{PY} -m jamflow.benchmark_cli --config {{input.config}}"
ONE_THREAD = "export NUMBA_NUM_THREADS=1 OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1; "
BENCH_SRC = [str(SRC / f) for f in ("benchmarking.py", "benchmark_cli.py")] + src("runs")
BENCH_CONFIG = str(bcli.config_path(ROOT))
_BENCH = {}


def bench_cfg():
    """The validated benchmarks config, loaded when a benchmarks rule is first needed."""
    if not _BENCH:
        try:
            _BENCH.update(bcli.load_config(BENCH_CONFIG, ROOT))
        except wfc.ConfigError as exc:
            print(f"jamflow config error: {exc}", file=sys.stderr)
            raise SystemExit(1)
    return _BENCH


def scaling_point_files(wc=None):
    return [f"{BENCH}/scaling/D{p['dim']}_N{p['n']}.csv" for p in bcli.scaling_points(bench_cfg())]


# Numerical-stress / precision tables of workflow/rules/stress.smk (another part of issue #6):
# listed in the `benchmarks` target once that rule file exists.
PRECISION = ([f"{BENCH}/precision.csv", f"{BENCH}/precision.md"]
             if (ROOT / "workflow" / "rules" / "stress.smk").exists() else [])


def _stem(name):
    return [f"{BENCH}/{name}.{ext}" for ext in ("csv", "md", "pdf", "png")]


rule bench_accuracy:
    """Engine error (flow p, mu, z; jamming strain, mu*) against CPU time over step cap and gap_tol."""
    input: config=BENCH_CONFIG, src=BENCH_SRC
    output: *_stem("accuracy"), f"{BENCH}/accuracy.runs.csv"
    params: stem=f"{BENCH}/accuracy"
    log: f"{BENCH}/logs/accuracy.log"
    threads: 2
    shell: ONE_THREAD + BJF + " accuracy --out {params.stem} > {log} 2>&1"


rule bench_solver:
    """EngineConfig(reuse_factor=False) against True: same trajectory, events, speed-up."""
    input: config=BENCH_CONFIG, src=BENCH_SRC
    output: *_stem("solver")
    params: stem=f"{BENCH}/solver"
    log: f"{BENCH}/logs/solver.log"
    threads: 2
    shell: ONE_THREAD + BJF + " solver --out {params.stem} > {log} 2>&1"


rule bench_scaling_point:
    """Cost per event and per unit strain of one (D, N) flow window."""
    input: config=BENCH_CONFIG, src=BENCH_SRC
    output: f"{BENCH}/scaling/D{{dim}}_N{{n}}.csv"
    wildcard_constraints: dim="[23]", n=r"\d+"
    log: f"{BENCH}/logs/scaling/D{{dim}}_N{{n}}.log"
    threads: 2
    shell: ONE_THREAD + BJF + " scaling-point --dim {wildcards.dim} --n {wildcards.n} --out {output} > {log} 2>&1"


rule bench_scaling:
    """Growth exponents of the cost against N."""
    input: config=BENCH_CONFIG, points=scaling_point_files, src=BENCH_SRC
    output: *_stem("scaling"), f"{BENCH}/scaling.exponents.csv"
    params: stem=f"{BENCH}/scaling"
    log: f"{BENCH}/logs/scaling.log"
    localrule: True
    shell: BJF + " scaling --points {input.points} --out {params.stem} > {log} 2>&1"


rule bench_statistics:
    """CI width of each Table 1 exponent against the number of jammed states / flow runs of a scene."""
    input:
        config=BENCH_CONFIG,
        scene_config=R + "/config.json",
        constructed=R + "/tables/constructed.csv",
        flow=R + "/tables/flow.csv",
        jammed=per_jammed("results/{scene}/runs/jam/{ens}/seed{seed}.h5"),
        src=BENCH_SRC,
    output:
        *_stem("statistics_{scene}"),
        f"{BENCH}/statistics_{{scene}}.extrapolation.csv",
        f"{BENCH}/statistics_{{scene}}.subsets.csv",
    params: stem=f"{BENCH}/statistics_{{scene}}"
    log: f"{BENCH}/logs/statistics_{{scene}}.log"
    shell:
        ONE_THREAD + BJF + " statistics --scene-config {input.scene_config} --constructed {input.constructed} "
        "--flow {input.flow} --jammed {input.jammed} --out {params.stem} > {log} 2>&1"


rule benchmarks:
    """results/benchmarks/: every table and figure, gathered in results/benchmarks/README.md."""
    input:
        config=BENCH_CONFIG,
        md=[f"{BENCH}/{name}.md" for name in ("accuracy", "solver", f"statistics_{SCENE['scene']}", "scaling")]
           + [p for p in PRECISION if p.endswith(".md")],
        rest=[f"{BENCH}/{name}.{ext}" for name in ("accuracy", "solver", f"statistics_{SCENE['scene']}", "scaling")
              for ext in ("csv", "pdf", "png")] + [p for p in PRECISION if p.endswith(".csv")],
    output: f"{BENCH}/README.md"
    localrule: True
    shell: BJF + " index --md {input.md} --out {output}"

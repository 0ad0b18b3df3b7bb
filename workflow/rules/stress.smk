# Numerical stress near jamming (issue #6): float64 p and omega_min of N = T^t T against a
# longdouble reference, on pruned and approaching-jam states of small systems and an engineered
# near-jammed ring. Justifies prune.COND_MAX_FLOAT64. Target: results/benchmarks/precision.csv.

PRECISION_SOURCES = src_files("precision")


rule precision:
    input: src=PRECISION_SOURCES
    output:
        csv="results/benchmarks/precision.csv",
        md="results/benchmarks/precision.md",
    log: "results/benchmarks/logs/precision.log"
    params: systems="--system 2,32,0.82 --system 3,32,0.62", seeds="1,2,3"
    threads: 1
    resources:
        mem_mb=1000,
        runtime=10,
    conda: ENV
    shell:
        "jamflow precision {params.systems} --seeds {params.seeds} --out {output.csv:q} --md {output.md:q} "
        "> {log:q} 2>&1"

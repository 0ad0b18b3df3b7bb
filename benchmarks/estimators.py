"""Print the estimators' own error table (bias and 95 % CI on synthetic draws of known answer,
at the default scene's sample sizes): python benchmarks/estimators.py [DRAWS]."""
import sys

from jamflow.bench.estimator_errors import error_table

if __name__ == "__main__":
    draws = int(sys.argv[1]) if len(sys.argv) > 1 else 5
    table = error_table(draws, log=lambda msg: print(msg, file=sys.stderr, flush=True))
    print(table.drop(columns=["sizes"]).to_string(index=False, float_format=lambda v: f"{v:.3g}"))

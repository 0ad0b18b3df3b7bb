"""Print one part of the stepped engine's run-time-versus-error front against the exact engine
(jamflow.bench.stepped_front.front_table): python benchmarks/stepped_front.py PART [N,...] [STEPS,...]
with PART cost, trajectory, flow or jamming (3D, phi 0.62; defaults N = 256, steps 2e-3,1e-3,5e-4).
`jamflow bench front` runs the same parts with every option and writes CSV and Markdown."""
import sys

from jamflow.bench.stepped_front import front_table

STRAINS = {"cost": 0.1, "trajectory": 0.1, "flow": 1.0, "jamming": 8.0}
"""Each part's strain (window, last checked strain, sampled strain, max strain)."""

if __name__ == "__main__":
    part = sys.argv[1] if len(sys.argv) > 1 else "cost"
    ns = [int(v) for v in (sys.argv[2] if len(sys.argv) > 2 else "256").split(",")]
    steps = [float(v) for v in (sys.argv[3] if len(sys.argv) > 3 else "2e-3,1e-3,5e-4").split(",")]
    seeds = list(range(1, 17)) if part in ("flow", "jamming") else [1]
    table = front_table(part, 3, ns, 0.62, steps, seeds, STRAINS[part], 0.3 if part == "flow" else 0.1,
                        log=lambda msg: print(msg, file=sys.stderr, flush=True))
    print(table.to_string(index=False, float_format=lambda v: f"{v:.4g}"))

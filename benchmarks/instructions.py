"""Engine cost counted by the CPU: instructions and cycles per event of a fixed window of
events, for comparing two checkouts on a shared machine.

CPU time on this kind of VM varies by up to 2x between hours, and by 20-40 % between two runs
of the same code a minute apart; the instructions of the same events are reproducible to
~0.1 % (cycles to ~20 %: they still see the neighbours' use of the caches). So an engine
change that makes the same trajectory (bitwise) can be judged by its instruction count,
and a change that trades work of one kind for another (factorisations against CG
iterations, say) by cycles over several alternating repetitions.

Each case runs in a child process under ``perf stat -D -1 --control fifo:...``, which counts
only the timed window (not the imports, the numba cache loads or the warm-up). BLAS is
pinned to one thread before numpy loads: a spinning OpenBLAS thread counts as work.

    python benchmarks/instructions.py                          # this checkout, every case
    python benchmarks/instructions.py --case s64 --src /tmp/base/src --reps 3
                                         # alternate this checkout and another (its src/)

Needs ``perf`` (Debian: linux-perf) and a CPU whose counters the VM exposes; says so in one
line otherwise. Cases: s32 / d32 (3D N = 32 phi 0.61 and 2D N = 32 phi 0.80, strain 0.02 -> 1.02 and
-> 2.02, the default scene's ensembles), s64 (3D N = 64 phi 0.62, strain 0.02 -> 0.42 from the isotropic
start), s128 (3D N = 128 phi 0.628, 0.02 -> 0.17), s256 (3D N = 256 phi 0.63, 0.02 -> 0.07),
d256 (2D N = 256 phi 0.80, 0.02 -> 0.32), w3 / w2 (the saved 3D / 2D N = 1000 windows of
tests/data, 300 steps after 20).
"""
from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CASES = {"s32": (3, 32, 0.61, 1.0), "d32": (2, 32, 0.80, 2.0), "s64": (3, 64, 0.62, 0.4),
         "s128": (3, 128, 0.628, 0.15), "s256": (3, 256, 0.63, 0.05),
         "d256": (2, 256, 0.80, 0.3),
         "w3": "flow_3d_n1000.npz", "w2": "flow_2d_n1000.npz"}
BLAS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def _child(case: str, control: str, ack: str) -> None:
    """Run one case, counting only its window: 'enable' / 'disable' to perf's control fifo."""
    for name in BLAS:
        os.environ[name] = "1"
    from jamflow.engine.packing import isotropic_packing
    from jamflow.engine.simulation import Simulation

    if isinstance(CASES[case], str):
        from jamflow.bench.measure import saved_state_simulation

        sim = saved_state_simulation(str(ROOT / "tests" / "data" / CASES[case]))
        for _ in range(20):
            sim.step()

        def window():
            for _ in range(300):
                sim.step()
    else:
        dim, n, phi, strain = CASES[case]
        sim = Simulation(*isotropic_packing(dim, n, phi, 1)[:3])
        while sim.strain < 0.02:
            sim.step()

        def window():
            end = sim.strain + strain
            while sim.strain < end and not sim.step().jammed:
                pass

    def tell(command: str) -> None:
        with open(control, "w") as out:
            out.write(command + "\n")
        with open(ack) as back:
            back.read(5)

    events = sim.events
    tell("enable")
    cpu = time.process_time()
    window()
    cpu = time.process_time() - cpu
    tell("disable")
    print(f"events={sim.events - events} cpu={cpu}")


def measure(case: str, src: str | None) -> dict:
    """instructions and cycles per event (millions) and CPU ms per event of ``case`` run from
    ``src`` (a checkout's src/ directory; None: the installed jamflow)."""
    with tempfile.TemporaryDirectory() as tmp:
        control, ack = os.path.join(tmp, "ctl"), os.path.join(tmp, "ack")
        os.mkfifo(control)
        os.mkfifo(ack)
        env = dict(os.environ, **dict.fromkeys(BLAS, "1"))
        if src:
            env["PYTHONPATH"] = src
        out = subprocess.run(["perf", "stat", "-x,", "-D", "-1", "--control", f"fifo:{control},{ack}",
                              "-e", "instructions:u,cycles:u", "--", sys.executable, __file__, "--child", case,
                              control, ack], env=env, capture_output=True, text=True, check=False)
    counts = {}
    for line in out.stderr.splitlines():
        fields = line.split(",")
        if len(fields) > 2 and fields[2] in ("instructions:u", "cycles:u") and fields[0].isdigit():
            counts[fields[2].split(":")[0]] = int(fields[0])
    result = dict(item.split("=") for item in out.stdout.split() if "=" in item)
    if out.returncode or len(counts) < 2 or "events" not in result:
        tail = (out.stderr.strip().splitlines() or ["no output"])[-1]
        raise SystemExit(f"instructions.py: case {case} from {src or 'this checkout'} failed: {tail}")
    events = int(result["events"])
    return {"events": events, "Minstr": counts["instructions"] / events / 1e6,
            "Mcycles": counts["cycles"] / events / 1e6, "cpu_ms": 1e3 * float(result["cpu"]) / events}


def main() -> None:
    if len(sys.argv) > 1 and sys.argv[1] == "--child":
        _child(*sys.argv[2:5])
        return
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--case", action="append", choices=sorted(CASES), help="a case (repeatable; default all)")
    parser.add_argument("--src", action="append", default=[], help="another checkout's src/ to alternate with")
    parser.add_argument("--reps", type=int, default=2, help="alternating repetitions")
    args = parser.parse_args()
    if shutil.which("perf") is None:
        raise SystemExit("instructions.py needs perf (Debian: apt install linux-perf)")
    sources = [None, *args.src]
    print(f"{'case':5s} {'source':28s} {'events':>7s} {'Minstr/ev':>10s} {'Mcycles/ev':>11s} {'CPU ms/ev':>10s}")
    for case in args.case or list(CASES):
        for _ in range(args.reps):
            for src in sources:
                m = measure(case, src)
                print(f"{case:5s} {(src or 'this checkout')[-28:]:28s} {m['events']:7d} {m['Minstr']:10.3f} "
                      f"{m['Mcycles']:11.3f} {m['cpu_ms']:10.3f}", flush=True)


if __name__ == "__main__":
    main()

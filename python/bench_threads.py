"""Benchmark: ris.ida on the paper's default grid (640 runs) with 1 and 2 threads, and the
cost of a run through Python against the command line's (`ris ida`'s ms_per_point).

    python python/bench_threads.py [--repeats 2] [--ris target/release/ris]

Prints the best of the repeats for each; a benchmark, not a test (the machine's other
load moves the numbers).
"""

import argparse
import json
import pathlib
import subprocess
import sys
import tempfile
import time

# this script's folder holds the package's source (python/ris, without its native
# module): import the installed package instead
HERE = pathlib.Path(__file__).resolve().parent
sys.path = [p for p in sys.path if pathlib.Path(p or ".").resolve() != HERE]
import ris  # noqa: E402

REPO = pathlib.Path(__file__).resolve().parents[1]


def python_study(threads: int) -> dict:
    """One default study through ris.ida: its summary, with the call's own wall time."""
    with tempfile.TemporaryDirectory() as d:
        start = time.perf_counter()
        study = ris.ida(threads=threads, out=d, progress=False, plots=False)
        s = dict(study.summary)
        s["call_s"] = time.perf_counter() - start
    return s


def cli_study(binary: str, threads: int) -> dict:
    """One default study through `ris ida`: the JSON it prints."""
    with tempfile.TemporaryDirectory() as d:
        out = subprocess.run(
            [binary, "ida", "--threads", str(threads), "--no-plots", "--out", d],
            capture_output=True, text=True, check=True,
        ).stdout
    return json.loads(out)


def best(f, repeats: int) -> dict:
    return min((f() for _ in range(repeats)), key=lambda s: s["wall_s"])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--ris", default=str(REPO / "target" / "release" / "ris"))
    a = ap.parse_args()
    one = best(lambda: python_study(1), a.repeats)
    two = best(lambda: python_study(2), a.repeats)
    cli = best(lambda: cli_study(a.ris, 2), a.repeats)
    n = two["points_run"]
    print(f"ris.ida, default grid ({n} runs), best of {a.repeats}:")
    print(f"  threads=1: {one['wall_s']:.3f} s (call {one['call_s']:.3f} s)")
    print(f"  threads=2: {two['wall_s']:.3f} s (call {two['call_s']:.3f} s)")
    print(f"  speed-up threads=2 / threads=1: {one['wall_s'] / two['wall_s']:.2f}x (goal >= 1.6x)")
    py_ms, call_ms = two["ms_per_point"], 1e3 * two["call_s"] / n
    print("per-run cost, threads=2:")
    print(f"  ris ida (CLI) ms_per_point:    {cli['ms_per_point']:.3f} ms")
    print(f"  ris.ida (Python) ms_per_point: {py_ms:.3f} ms ({100 * (py_ms / cli['ms_per_point'] - 1):+.1f}%)")
    print(f"  ris.ida whole call per run:    {call_ms:.3f} ms ({100 * (call_ms / cli['ms_per_point'] - 1):+.1f}%, with reading the tables back)")


if __name__ == "__main__":
    main()

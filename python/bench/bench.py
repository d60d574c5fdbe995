"""The Python package's speed against the command line (a benchmark, not a test).

    python python/bench/bench.py [--koparka target/release/koparka] [--rounds 5]

1. `koparka.run` of case a (recorded, pictures drawn: what `koparka run` does) against the
   command line's wall time less its process start (`koparka --version`), best of the rounds.
   Also case a not recorded and without pictures, the package's default.
2. States to numpy: a 100 s run of case a records 200 000 states (the most a recording keeps);
   `Recording.states()` reads them all to arrays, and `Run.states` of the run itself; the rate is
   given per million states.
"""

import argparse
import os
import subprocess
import tempfile
import time
from pathlib import Path

import koparka

ROOT = Path(__file__).resolve().parents[2]
CASE_A = ROOT / "scenes" / "krajewski2012_case_a.toml"


def best(f, rounds):
    times = []
    for _ in range(rounds):
        t = time.perf_counter()
        f()
        times.append(time.perf_counter() - t)
    return min(times), times


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--koparka", default=str(ROOT / "target" / "release" / "koparka"))
    p.add_argument("--rounds", type=int, default=5)
    a = p.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="koparka-bench-"))
    cli = [a.koparka]
    start, _ = best(lambda: subprocess.run(cli + ["--version"], check=True, capture_output=True), a.rounds * 4)
    # In rounds, the command line and then Python in each, since a shared machine drifts: the
    # median of the rounds' ratios, with their range.
    ratios, wholes, pys = [], [], []
    for _ in range(a.rounds):
        whole, _ = best(lambda: subprocess.run(cli + ["run", str(CASE_A), "--out", str(tmp / "cli")], check=True, capture_output=True), 3)
        py, _ = best(lambda: koparka.run(CASE_A, record=tmp / "py" / "krajewski2012_case_a.mcap", pictures=True), 3)
        wholes.append(whole)
        pys.append(py)
        ratios.append(py / (whole - start))
    ratios.sort()
    whole, py = sorted(wholes)[len(wholes) // 2], sorted(pys)[len(pys) // 2]
    bare, _ = best(lambda: koparka.run(CASE_A), a.rounds)
    print(f"process start (koparka --version)            {start * 1e3:8.1f} ms")
    print(f"koparka run case a (record + 2 pictures)     {whole * 1e3:8.1f} ms (median round), less the start {(whole - start) * 1e3:.1f} ms")
    print(f"koparka.run(case a, record=, pictures=True)  {py * 1e3:8.1f} ms (median round)")
    print(f"  Python / (CLI less its start): median {ratios[len(ratios) // 2]:.3f}, rounds {ratios[0]:.3f}–{ratios[-1]:.3f}")
    print(f"koparka.run(case a)  (no file, no pictures)  {bare * 1e3:8.1f} ms")
    long = tmp / "long.mcap"
    t = time.perf_counter()
    run = koparka.run(CASE_A, set={"simulation.duration_s": 100.0}, record=long)
    took = time.perf_counter() - t
    n = len(run.states["t_s"])
    print(f"100 s of case a recorded: {n} states in {took:.2f} s ({os.path.getsize(long) / 1e6:.0f} MB)")
    rec = koparka.Recording(long)
    read, times = best(lambda: rec.states(), max(2, a.rounds // 2))
    print(f"Recording.states(): {n} states to numpy in {read:.3f} s = {read / n * 1e6:.3f} s per million states")
    nn = len(rec.states(50.0, 50.5)["t_s"])
    piece, _ = best(lambda: rec.states(50.0, 50.5), a.rounds)
    print(f"Recording.states(50.0, 50.5): {nn} states in {piece * 1e3:.1f} ms (reads up to t1, then stops)")


if __name__ == "__main__":
    main()

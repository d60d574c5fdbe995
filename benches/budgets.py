#!/usr/bin/env python3
"""Instruction budgets: counts, under valgrind's callgrind, the instructions each workload of
`koparka-budgets` spends inside its `measured` region, per step or per recorded state, and fails
when one exceeds its budget in benches/budgets.toml by more than the tolerance.

Instructions, not seconds: the same binary on the same inputs counts the same whatever else the
machine is doing, so a lost inlining or a stepping loop no longer taking its AVX2 path shows as a
failure in CI rather than as noise in a benchmark.

    cargo build --release -p koparka-budgets
    python3 benches/budgets.py target/release/koparka-budgets            # check
    python3 benches/budgets.py target/release/koparka-budgets --update   # write today's counts as the budgets
"""

import argparse
import pathlib
import re
import subprocess
import sys
import tempfile
import tomllib

BUDGETS = pathlib.Path(__file__).with_name("budgets.toml")


def count(binary: str, workload: str) -> tuple[int, int]:
    """Instructions callgrind counted inside `measured`, and the work the workload reports."""
    with tempfile.TemporaryDirectory() as tmp:
        out = pathlib.Path(tmp) / "callgrind.out"
        run = subprocess.run(
            ["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}", "--collect-atstart=no",
             "--toggle-collect=*measured*", binary, workload],
            capture_output=True, text=True, timeout=1800)
        if run.returncode != 0:
            sys.exit(f"{workload}: valgrind or the workload failed ({run.returncode}):\n{run.stderr[-3000:]}")
        text = out.read_text()
        m = re.search(r"^(?:summary|totals):\s+(\d+)", text, re.M)
        if not m:
            sys.exit(f"{workload}: no instruction total in callgrind's output")
        return int(m.group(1)), int(run.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("binary", help="the release build of koparka-budgets")
    ap.add_argument("--update", action="store_true", help="write the counts measured now as the budgets")
    args = ap.parse_args()
    spec = tomllib.loads(BUDGETS.read_text())
    tolerance = spec["tolerance"]
    failed, lines = [], []
    for name, b in spec["workload"].items():
        total, done = count(args.binary, name)
        if done <= 0:
            sys.exit(f"{name}: the workload did no work")
        per = total / done
        budget = b["instructions"]
        verdict = "ok"
        if per > budget * (1 + tolerance):
            verdict = "OVER BUDGET"
            failed.append(name)
        elif per < budget * (1 - 3 * tolerance):
            verdict = "well under: lower the budget (--update)"
        print(f"{name:<18} {per:>10.0f} instructions a {b['per']:<6} budget {budget:>8} ({per / budget - 1:+.1%}) {verdict}")
        lines.append((name, b["per"], round(per)))
    if args.update:
        body = [l for l in BUDGETS.read_text().splitlines() if not l.startswith("[workload.") and not l.startswith(("per =", "instructions ="))]
        head = "\n".join(l for l in body if l.strip()).rstrip() + "\n"
        for name, per_what, n in lines:
            head += f"\n[workload.{name}]\nper = \"{per_what}\"\ninstructions = {n}\n"
        BUDGETS.write_text(head)
        print(f"wrote {BUDGETS}")
    elif failed:
        sys.exit(f"over budget by more than {tolerance:.0%}: {', '.join(failed)} (a change that costs this much says why, and updates benches/budgets.toml with --update)")


if __name__ == "__main__":
    main()

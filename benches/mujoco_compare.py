#!/usr/bin/env python3
"""koparka's speed against MuJoCo's on the same machine, in one run (the Performance issue's yardstick).

MuJoCo (PyPI `mujoco`) steps the paper's case-a linkage: three hinges about z with the links'
masses, centres of mass and inertias diag(0.1 B, B, B) (docs/model.md §3, §8), each cylinder replaced
by its linearized spring and damper K L'(a)², C L'(a)² at the impact pose (docs/model.md §8), gravity
9.81 along -y, RK4 at dt = 1e-5 s, through its C rollout (no Python per step). koparka runs case a
as a user starts it (`koparka run`, recording and pictures included) for 0.1 s and for 2 s; the
marginal rate is the extra steps over the extra wall time, so that process start and the two
pictures, which do not grow with the run, are left out. What the recorder costs the run is the
difference between a 10 s run recorded as by default and the same run recording a state every
10 ms, over the difference in states recorded (`koparka info` counts them), in wall time (what the
run waits: little, while the recorder's thread keeps up beside the stepping on a core of its own)
and in CPU time (what recording burns on both threads: the samples built, encoding, compression). It also runs `cargo bench --bench step`
for the pure stepping rate, unless --no-step-bench, with the six-coordinate machine of docs/model.md §8
beside MuJoCo's RK4 on the same tree (its springs the cylinders' linearized ones, its supports
MuJoCo contacts; tests/six_coordinates.rs writes that tree). Then, unless --no-growth, the growth table:
wall time and peak memory (GNU time's maximum RSS) of `koparka run` for 0.1, 1, 10 and 100 s.

The machines this runs on are shared and their speed drifts, so every comparison is made in
rounds, MuJoCo and koparka one after the other in each (the whole run, the stepping bench and the
six-coordinate machine), and the median of the rounds' ratios is printed with the rounds' spread.

Usage: python3 benches/mujoco_compare.py [--koparka target/release/koparka] [--rounds 5] [--no-step-bench] [--no-growth]
"""

import statistics

import argparse
import math
import os
import re
import resource
import subprocess
import sys
import tempfile
import time
import tomllib

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCENE = os.path.join(ROOT, "scenes", "krajewski2012_case_a.toml")
DT = 1e-5


def impact_working_angles(koparka, out):
    """The working angles at the impact, as koparka's recording of case a gives them (a at the pre-impact state)."""
    subprocess.run([koparka, "run", SCENE, "--out", out, "--set", "recording.interval_s=1e-3"], check=True, capture_output=True)
    csv = os.path.join(out, "a.csv")
    subprocess.run([koparka, "export", os.path.join(out, "krajewski2012_case_a.mcap"), "--csv", csv], check=True, capture_output=True)
    with open(csv) as f:
        header = f.readline().strip().split(",")
        for line in f:
            row = dict(zip(header, line.strip().split(",")))
            if row["phase"] == "pre_impact":
                return [float(row[f"a{i}_rad"]) for i in (1, 2, 3)]
    raise SystemExit("no impact in case a's recording")


def cylinder_length(link, parent_len, q):
    """L(q) of a link's cylinder across its own joint: |pivot + R(q) b - a| in the parent's frame (docs/model.md §4)."""
    a = link["cylinder"]["parent_point_m"]
    b = link["cylinder"]["child_point_m"]
    s, c = math.sin(q), math.cos(q)
    x = parent_len + c * b[0] - s * b[1] - a[0]
    y = s * b[0] + c * b[1] - a[1]
    return math.hypot(x, y)


def mjcf(scene, a):
    links = scene["machine"]["links"]
    bodies, close = "", ""
    parent_len = 0.0
    for i, l in enumerate(links):
        h = 1e-6
        d1 = (cylinder_length(l, parent_len, a[i] + h) - cylinder_length(l, parent_len, a[i] - h)) / (2 * h)
        k = l["cylinder"]["stiffness_n_per_m"] * d1 * d1
        c = l["cylinder"]["damping_n_s_per_m"] * d1 * d1
        B = l["inertia_kg_m2"]
        com = (l["com_m"] * math.cos(l["com_angle_rad"]), l["com_m"] * math.sin(l["com_angle_rad"]))
        bodies += (
            f'<body name="{l["name"]}" pos="{parent_len} 0 0">'
            f'<joint name="{l["name"]}" type="hinge" axis="0 0 1" stiffness="{k!r}" damping="{c!r}" springref="{a[i]!r}" ref="0"/>'
            f'<inertial pos="{com[0]!r} {com[1]!r} 0" mass="{l["mass_kg"]!r}" diaginertia="{0.1 * B!r} {B!r} {B!r}"/>'
        )
        close += "</body>"
        parent_len = l["length_m"]
    return (
        f'<mujoco><option timestep="{DT}" integrator="RK4" gravity="0 -9.81 0"/>'
        f"<worldbody>{bodies}{close}</worldbody></mujoco>"
    )


def mujoco_rate(xml, a, steps=200_000, repeats=3):
    import mujoco
    import numpy as np
    from mujoco import rollout

    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    data.qpos[:] = a
    mujoco.mj_forward(model, data)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state = np.empty(mujoco.mj_stateSize(model, spec))
    mujoco.mj_getState(model, data, state, spec)
    best = math.inf
    for _ in range(repeats):
        t = time.perf_counter()
        rollout.rollout(model, data, state[None, :], nstep=steps)
        best = min(best, time.perf_counter() - t)
    return steps / best


def wall(cmd):
    return wall_and_cpu(cmd)[0]


def koparka_marginal(koparka, out, runs=5):
    short = min(wall([koparka, "run", SCENE, "--out", out]) for _ in range(runs))
    long = min(wall([koparka, "run", SCENE, "--out", out, "--set", "simulation.duration_s=2"]) for _ in range(runs))
    return (200_000 - 10_000) / (long - short), short, long


def states_recorded(koparka, recording):
    o = subprocess.run([koparka, "info", recording], check=True, capture_output=True, text=True).stdout
    return int(re.search(r"/state\s+\S+\s+(\d+) messages", o).group(1))


def wall_and_cpu(cmd):
    """Wall seconds of `cmd`, and the CPU seconds (user and system, every thread) it took."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = time.perf_counter()
    subprocess.run(cmd, check=True, capture_output=True)
    secs = time.perf_counter() - t
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return secs, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def recorder_cost(koparka, out, runs=5):
    """What recording costs a 10 s run of case a per recorded state, recorded as by default against a
    state every 10 ms: in wall time (best of `runs` each) and in CPU time (the least of each)."""
    mcap = os.path.join(out, "krajewski2012_case_a.mcap")
    walls, cpus, states = [], [], []
    for interval in ([], ["--set", "recording.interval_s=1e-2"]):
        cmd = [koparka, "run", SCENE, "--out", out, "--set", "simulation.duration_s=10", *interval]
        taken = [wall_and_cpu(cmd) for _ in range(runs)]
        walls.append(min(w for w, _ in taken))
        cpus.append(min(c for _, c in taken))
        states.append(states_recorded(koparka, mcap))
    extra = states[0] - states[1]
    return (walls[0] - walls[1]) / extra, (cpus[0] - cpus[1]) / extra, states[0]


def step_bench():
    """koparka's pure stepping rates: case a on the planar path, and the six-coordinate machine."""
    words = ["case a (strikes", "six coordinates"]
    o = subprocess.run(["cargo", "bench", "--bench", "step", "--", *words], cwd=ROOT, check=True, capture_output=True, text=True).stdout
    rate = lambda pattern: (lambda m: float(m.group(1)) * 1e6 if m else None)(re.search(pattern + r".*?([0-9.]+) M steps/s", o))
    return rate(r"case a \(strikes = first\)"), rate(r"six coordinates")


def six_coordinate_mujoco_rate():
    """MuJoCo's RK4 on the six-coordinate tree (docs/model.md §8) with the same springs and supports, from
    the JSON tests/six_coordinates.rs writes (run `cargo test --test six_coordinates` first)."""
    tree = os.path.join(ROOT, "target", "tmp", "six_coordinates_rate.json")
    if not os.path.exists(tree):
        return None
    o = subprocess.run([sys.executable, os.path.join(ROOT, "tests", "mujoco_tree.py"), "rate", tree], check=True, capture_output=True, text=True).stdout
    m = re.search(r"mujoco_rk4_steps_per_s\s+([0-9.e+]+)", o)
    return float(m.group(1)) if m else None


def growth(koparka, out):
    rows = []
    for d in (0.1, 1.0, 10.0, 100.0):
        cmd = ["/usr/bin/time", "-f", "%e %M", koparka, "run", SCENE, "--out", out, "--set", f"simulation.duration_s={d}"]
        r = subprocess.run(cmd, check=True, capture_output=True, text=True)
        secs, kib = r.stderr.strip().splitlines()[-1].split()
        size = os.path.getsize(os.path.join(out, "krajewski2012_case_a.mcap"))
        rows.append((d, float(secs), int(kib) / 1024, size / 1e6))
    return rows


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--koparka", default=os.path.join(ROOT, "target", "release", "koparka"))
    p.add_argument("--rounds", type=int, default=5)
    p.add_argument("--no-step-bench", action="store_true")
    p.add_argument("--no-growth", action="store_true")
    args = p.parse_args()
    with open(SCENE, "rb") as f:
        scene = tomllib.load(f)
    with tempfile.TemporaryDirectory() as out:
        a = impact_working_angles(args.koparka, out)
        xml = mjcf(scene, a)
        rounds = []
        # Each round: MuJoCo on case a's linkage, the whole run, the stepping bench and MuJoCo's
        # six-coordinate tree, then case a's linkage again; every ratio is taken within its round.
        for _ in range(args.rounds):
            # Best of three rollouts: MuJoCo's rate swings by half from second to second on a shared machine.
            mj = mujoco_rate(xml, a)
            rate, short, long = koparka_marginal(args.koparka, out)
            per_state, cpu_state, states = recorder_cost(args.koparka, out)
            s, six = step_bench() if not args.no_step_bench else (None, None)
            mj6 = six_coordinate_mujoco_rate() if six else None
            mj_after = mujoco_rate(xml, a)
            rounds.append({"mj": mj, "whole": rate, "short": short, "long": long, "step": s, "six": six, "mj6": mj6, "per_state": per_state, "cpu_state": cpu_state, "states": states, "mj_around": 0.5 * (mj + mj_after)})
        med = lambda key: statistics.median(r[key] for r in rounds)
        spread = lambda ratios: f"{statistics.median(ratios):5.2f} x MuJoCo ({min(ratios):.2f}-{max(ratios):.2f})"
        print(f"{args.rounds} rounds, each MuJoCo, koparka, MuJoCo; medians, and the rounds' range of each ratio")
        print(f"MuJoCo RK4 (C rollout), case a's linkage, dt = 1e-5 s: {med('mj') / 1e3:8.1f} k steps/s")
        print(f"koparka run, case a as a user starts it:     0.1 s in {med('short'):.3f} s, 2 s in {med('long'):.3f} s wall")
        print(f"  marginal rate, recording and pictures included: {med('whole') / 1e3:8.1f} k steps/s = {spread([r['whole'] / r['mj'] for r in rounds])}")
        costs = [1e6 * r["per_state"] for r in rounds]
        cpu = [1e6 * r["cpu_state"] for r in rounds]
        print(f"  recording, a 10 s run ({rounds[0]['states']} states as by default against one every 10 ms), a recorded state costs:")
        print(f"    the run's wall time {statistics.median(costs):5.2f} us ({min(costs):.2f} to {max(costs):.2f}); CPU time, both threads, {statistics.median(cpu):5.2f} us ({min(cpu):.2f} to {max(cpu):.2f})")
        if all(r["step"] for r in rounds):
            steps = [r["step"] / r["mj_around"] for r in rounds]
            print(f"koparka stepping alone (cargo bench --bench step): {med('step') / 1e3:8.1f} k steps/s = {spread(steps)}")
        if all(r["six"] and r["mj6"] for r in rounds):
            six = [r["six"] / r["mj6"] for r in rounds]
            print(f"six-coordinate machine (docs/model.md §8): MuJoCo RK4 {med('mj6') / 1e3:8.1f} k steps/s, koparka {med('six') / 1e3:8.1f} k steps/s = {spread(six)}")
        elif not args.no_step_bench:
            print("six-coordinate machine: run `cargo test --test six_coordinates` first for MuJoCo's side")
        if not args.no_growth:
            print("growth of `koparka run` case a:   simulated s   wall s   peak RSS MiB   recording MB")
            for d, secs, mib, mb in growth(args.koparka, out):
                print(f"                                  {d:11.1f} {secs:8.2f} {mib:14.1f} {mb:14.1f}")


if __name__ == "__main__":
    sys.exit(main())

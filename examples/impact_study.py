"""The bucket's deflection rate φ̇ after the impact: the paper's three cases at three restitutions.

    python examples/impact_study.py [--out impact_study.png]

Krajewski (2012) strikes a fixed obstacle with the bucket's cutting edge in three poses (cases a,
b and c). Each case is run here at k = 0.6, 0.8 and 1.0 with `koparka.run` (nothing recorded: the
states come back as numpy arrays, the rows `koparka export --csv` would give), and φ̇ of the bucket
is drawn against the time since the impact with matplotlib, one panel per case. The figure is
saved; the table printed gives each run's impulse and the jump of the bucket's φ̇, which the
impact map makes (1 + k) times the edge's normal velocity over its lever (docs/model.md §6).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import koparka  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
CASES = ["a", "b", "c"]
RESTITUTIONS = [0.6, 0.8, 1.0]


def study():
    """Every case at every restitution: (case, k, run)."""
    runs = []
    for case in CASES:
        scene = ROOT / "scenes" / f"krajewski2012_case_{case}.toml"
        for k in RESTITUTIONS:
            runs.append((case, k, koparka.run(scene, set={"contact.restitution": k})))
    return runs


def figure(runs, window_s=0.03):
    fig, axes = plt.subplots(1, len(CASES), figsize=(13, 4.2), sharey=True, constrained_layout=True)
    for ax, case in zip(axes, CASES):
        for c, k, run in runs:
            if c != case:
                continue
            t_impact = run.impacts[0]["t_s"]
            s = run.states
            t_ms = (s["t_s"] - t_impact) * 1e3
            keep = (t_ms >= -0.1 * window_s * 1e3) & (t_ms <= window_s * 1e3)
            ax.plot(t_ms[keep], s["bucket.phidot_rad_per_s"][keep], label=f"k = {k}")
        ax.axvline(0.0, color="0.6", lw=0.8, ls="--")
        ax.set_title(f"case {case}, bucket")
        ax.set_xlabel("time since the impact [ms]")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("deflection rate φ̇ [rad/s]")
    axes[-1].legend()
    return fig


def table(runs):
    lines = ["case  k     impulse [N·s]  jump of the bucket's φ̇ [rad/s]"]
    for case, k, run in runs:
        i = run.impacts[0]
        lines.append(f"{case:<5} {k:<5} {i['impulse_n_s']:>13.2f}  {i['phidot_jump_rad_per_s'][-1]:+.5f}")
    return "\n".join(lines)


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", default="impact_study.png", help="the figure (PNG)")
    a = p.parse_args()
    runs = study()
    print(table(runs))
    figure(runs).savefig(a.out, dpi=110)
    print(a.out)


if __name__ == "__main__":
    main()

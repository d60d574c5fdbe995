#!/usr/bin/env python3
"""An independent check of koparka's oil columns (docs/model.md §9) on one link, in plain Python,
written from the spec and not from koparka's code: the link of tests/data/one_link_hydraulic.toml,
its static start on the oil (q(0) = a(0), the rod side at the back pressure, the cap side holding
gravity), the metered flow of the drive, the chamber pressures with leakage and the rod's friction,
integrated by an adaptive Dormand-Prince 5(4) method (not koparka's fixed-step RK4) to a tight
tolerance. It then compares the joint angle, its rate and both pressures with what koparka recorded,
and checks the oil's energy balance of §9 along its own solution.

Usage: independent_hydraulic.py STATES.csv   (koparka export of a run of tests/data/one_link_hydraulic.toml)
"""

import csv
import math
import sys

# The scene, as its file gives it.
M, B, C, G = 100.0, 5.0, 1.0, 9.81
BORE, ROD, L0, S = 0.08, 0.045, 1.0, 0.8
V0 = (5e-4, 6e-4)
BETA, P_BACK, G_L, F = 1.5e9, 1.0e6, 2e-12, 2.0e3
RATE, KICK = 0.5, 0.05
A = math.pi * BORE**2 / 4.0
a = math.pi * (BORE**2 - ROD**2) / 4.0
I_O = B + M * C * C


def length(q):
    """The cylinder from (0, -1) on the chassis to the link's point (1, 0) turned by q."""
    x, y = math.cos(q), math.sin(q) + 1.0
    l = math.hypot(x, y)
    # dL/dq = (x dx/dq + y dy/dq) / L with dx/dq = -sin q, dy/dq = cos q.
    return l, (-x * math.sin(q) + y * math.cos(q)) / l


def rhs(t, y):
    q, qd, pa, pb = y
    l, lp = length(q)
    _, lpa = length(RATE * t)
    s = l - L0
    sdot, cmd = lp * qd, lpa * RATE
    va, vb = V0[0] + A * s, V0[1] + a * (S - s)
    ql = G_L * (pa - pb)
    f_rod = pa * A - pb * a - F * sdot
    qdd = (f_rod * lp - M * G * C * math.cos(q)) / I_O
    dpa = BETA / va * (A * cmd - A * sdot - ql)
    dpb = BETA / vb * (-a * cmd + a * sdot + ql)
    return [qd, qdd, dpa, dpb]


def start():
    """q(0) = a(0) = 0; the rod force that holds gravity there, the rod side at p_back."""
    _, lp = length(0.0)
    f = M * G * C / lp
    assert f >= 0.0
    return [0.0, RATE + KICK, (f + P_BACK * a) / A, P_BACK]


# Dormand-Prince 5(4) coefficients.
C2 = [0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1, 1]
AA = [
    [],
    [1 / 5],
    [3 / 40, 9 / 40],
    [44 / 45, -56 / 15, 32 / 9],
    [19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729],
    [9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656],
    [35 / 384, 0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84],
]
B5 = [35 / 384, 0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84, 0]
B4 = [5179 / 57600, 0, 7571 / 16695, 393 / 640, -92097 / 339200, 187 / 2100, 1 / 40]
SCALE = [1e-3, 1e-2, 1e6, 1e6]


def dp45(t, y, t_end, h, tol=1e-11):
    """Integrates from t to t_end adaptively; returns the state and the last step size."""
    while t < t_end:
        h = min(h, t_end - t)
        k = []
        for i in range(7):
            yi = [y[j] + h * sum(AA[i][m] * k[m][j] for m in range(i)) for j in range(4)]
            k.append(rhs(t + C2[i] * h, yi))
        y5 = [y[j] + h * sum(B5[m] * k[m][j] for m in range(7)) for j in range(4)]
        y4 = [y[j] + h * sum(B4[m] * k[m][j] for m in range(7)) for j in range(4)]
        err = max(abs(y5[j] - y4[j]) / SCALE[j] for j in range(4))
        if err <= tol:
            t, y = t + h, y5
        h *= min(5.0, max(0.2, 0.9 * (tol / max(err, 1e-300)) ** 0.2))
    return y, h


def oil_energy(y):
    l, _ = length(y[0])
    s = l - L0
    return ((V0[0] + A * s) * y[2] ** 2 + (V0[1] + a * (S - s)) * y[3] ** 2) / (2 * BETA)


def main():
    rows = [r for r in csv.DictReader(open(sys.argv[1])) if r["phase"] == "step"]
    assert len(rows) > 1000, f"{len(rows)} rows"
    y, t, h = start(), 0.0, 1e-6
    first = rows[0]
    for key, want in [("q1_rad", y[0]), ("cyl_p_cap1_pa", y[2]), ("cyl_p_rod1_pa", y[3])]:
        got = float(first[key])
        assert abs(got - want) <= 1e-9 * max(1.0, abs(want)), f"start {key}: koparka {got}, here {want}"
    worst = {"q": 0.0, "qd": 0.0, "p_cap": 0.0, "p_rod": 0.0}
    for r in rows:
        t_next = float(r["t_s"])
        y, h = dp45(t, y, t_next, h)
        t = t_next
        for name, j, col, scale in [
            ("q", 0, "q1_rad", 1.0),
            ("qd", 1, "qd1_rad_per_s", 1.0),
            ("p_cap", 2, "cyl_p_cap1_pa", 1e6),
            ("p_rod", 3, "cyl_p_rod1_pa", 1e6),
        ]:
            worst[name] = max(worst[name], abs(float(r[col]) - y[j]) / scale)
        # The oil's elastic energy as koparka's ledger holds it.
        e = oil_energy(y)
        assert abs(float(r["oil_j"]) - e) <= 1e-6 * max(1.0, e), f"t = {t}: oil energy {r['oil_j']} vs {e}"
    print(
        "independent oil column: koparka and Dormand-Prince agree to "
        + ", ".join(f"{k} {v:.2e}" for k, v in worst.items())
        + " (rad, rad/s, MPa) over "
        + f"{len(rows)} states"
    )
    # RK4 at 1e-5 s on a 60 Hz column: its error is far inside these.
    for name, bound in [("q", 1e-9), ("qd", 1e-6), ("p_cap", 1e-4), ("p_rod", 1e-4)]:
        assert worst[name] < bound, f"{name} differs by {worst[name]:e}"
    # The run moved: the drive metered oil and the kick rang the column.
    last = rows[-1]
    assert float(last["q1_rad"]) > 0.09 and float(last["flow_work_j"]) > 0.0 and float(last["friction_loss_j"]) > 0.0
    assert abs(float(last["ledger_error_j"])) < 1e-8 * max(1.0, abs(float(last["flow_work_j"])))


if __name__ == "__main__":
    main()

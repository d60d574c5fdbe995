#!/usr/bin/env python3
"""An independent implementation of docs/model.md for the paper's cases, in plain Python,
written from the spec and not from koparka's code: world-frame attachment points straight from the
docs/model.md §4 table, Jacobians and velocity-product accelerations by finite differences, its own
inverse kinematics, static balance, RK4, event location and impact map. It then compares with what
koparka recorded for the same case.

Usage: independent_model.py CASE SUMMARY.json STATES.csv   (CASE is a, b or c)
"""

import csv
import json
import math
import sys

L = (5.60, 2.70, 1.60)
M = (4200.0, 1950.0, 1100.0)
B = (5600.0, 1500.0, 250.0)
C = (2.96, 0.86, 0.77)
EPS = (0.242, 0.210, 0.690)
E = (0.96, 2.53, 2.53)
D = (2.34, 0.74, 0.73)
RHO, BETA, MU, GAMMA, ETA, ALPHA_L = 0.381, 0.960, 0.250, 0.585, 0.690, 2.262
G = 9.81
K = {"a": (9.80e8, 2.93e7, 5.16e7), "b": (8.02e7, 2.93e7, 5.16e7), "c": (2.110e9, 3.06e7, 3.81e7)}
CD = {"a": (4.90e6, 1.46e5, 2.58e5), "b": (4.01e5, 1.47e5, 2.58e5), "c": (1.055e7, 1.53e5, 1.91e5)}
POSE = {"a": (155.0, 1.2, -4.0), "b": (125.0, 3.1, -2.9), "c": (155.0, 1.3, 3.5)}
RATES = {"a": (0.2, -0.5, -1.0), "b": (0.0, -0.5, -1.0), "c": (0.0, -0.5, 0.0)}
APPROACH, DT, RESTITUTION = 0.0087, 1e-5, 0.8


def u(x):
    return (math.cos(x), math.sin(x))


def add(a, b, s=1.0):
    return (a[0] + s * b[0], a[1] + s * b[1])


def points(q):
    """Pins, centres of mass, the edge K and the cylinder ends, all in the world (docs/model.md §3-4)."""
    t1 = q[0]
    t2 = t1 + q[1]
    t3 = t2 + q[2]
    o = (0.0, 0.0)
    e = add(o, u(t1), L[0])
    h = add(e, u(t2), L[1])
    k = add(h, u(t3), L[2])
    coms = [add(o, u(t1 + EPS[0]), C[0]), add(e, u(t2 + EPS[1]), C[1]), add(h, u(t3 + EPS[2]), C[2])]
    cyl = [
        (add(o, u(-BETA - RHO), E[0]), add(o, u(t1), D[0])),
        (add(e, u(t1 + math.pi - GAMMA), E[1]), add(e, u(t2 + math.pi + ETA), D[1])),
        (add(h, u(t2 + math.pi - MU), E[2]), add(h, u(t3 + ALPHA_L), D[2])),
    ]
    return coms, k, cyl


def lengths(q):
    _, _, cyl = points(q)
    return [math.dist(a, b) for a, b in cyl]


def jac(f, q, h=1e-6):
    """Central-difference Jacobian of a function returning a list of 2D points."""
    cols = []
    for j in range(3):
        qp = list(q); qm = list(q)
        qp[j] += h; qm[j] -= h
        fp, fm = f(qp), f(qm)
        cols.append([((a[0] - b[0]) / (2 * h), (a[1] - b[1]) / (2 * h)) for a, b in zip(fp, fm)])
    return cols  # cols[j][i] = d point_i / d q_j


def solve3(a, b):
    a = [row[:] + [b[i]] for i, row in enumerate(a)]
    for c in range(3):
        p = max(range(c, 3), key=lambda r: abs(a[r][c]))
        a[c], a[p] = a[p], a[c]
        for r in range(3):
            if r != c:
                f = a[r][c] / a[c][c]
                a[r] = [x - f * y for x, y in zip(a[r], a[c])]
    return [a[i][3] / a[i][i] for i in range(3)]


def all_points(q):
    coms, k, _ = points(q)
    return coms + [k]


def mass_and_bias(q, qd):
    """M from body Jacobians; h from the velocity-product accelerations d²p/ds² along q̇, and gravity."""
    jc = jac(all_points, q)
    m = [[0.0] * 3 for _ in range(3)]
    for i in range(3):
        for j in range(3):
            for l in range(3):
                m[j][l] += M[i] * (jc[j][i][0] * jc[l][i][0] + jc[j][i][1] * jc[l][i][1])
        for j in range(i + 1):
            for l in range(i + 1):
                m[j][l] += B[i]
    s = 1e-4 / max(1e-9, math.sqrt(sum(x * x for x in qd)))
    pp = all_points([a + s * b for a, b in zip(q, qd)])
    p0 = all_points(q)
    pm = all_points([a - s * b for a, b in zip(q, qd)])
    avp = [((a[0] - 2 * b[0] + c[0]) / s**2, (a[1] - 2 * b[1] + c[1]) / s**2) for a, b, c in zip(pp, p0, pm)]
    h = [0.0] * 3
    for i in range(3):
        for j in range(3):
            h[j] += M[i] * (jc[j][i][0] * avp[i][0] + jc[j][i][1] * (avp[i][1] + G))
    return m, h, jc


def dlen(q, i, h=1e-7):
    qp = list(q); qm = list(q)
    qp[i] += h; qm[i] -= h
    return (lengths(qp)[i] - lengths(qm)[i]) / (2 * h)


def cylinder_q(q, qd, a, ad, case):
    lq, la = lengths(q), lengths(a)
    out = []
    for i in range(3):
        d1q, d1a = dlen(q, i), dlen(a, i)
        delta = lq[i] - la[i]
        rate = d1q * qd[i] - d1a * ad[i]
        f = K[case][i] * delta + CD[case][i] * rate
        out.append(-f * d1q)
    return out


def ik(case):
    psi, x, y = POSE[case]
    t3 = -math.radians(psi)
    h = (x - L[2] * math.cos(t3), y - L[2] * math.sin(t3))
    d2 = h[0] ** 2 + h[1] ** 2
    q2 = -math.acos((d2 - L[0] ** 2 - L[1] ** 2) / (2 * L[0] * L[1]))
    t1 = math.atan2(h[1], h[0]) - math.atan2(L[1] * math.sin(q2), L[0] + L[1] * math.cos(q2))
    q3 = t3 - t1 - q2
    q3 = (q3 + math.pi) % (2 * math.pi) - math.pi
    return [t1, q2, q3]


def balance(a, case):
    """Newton on gravity against the cylinders at rest, with the drive held at a."""
    q = list(a)
    zero = [0.0] * 3
    for _ in range(40):
        def r(q):
            _, h, _ = mass_and_bias(q, [1e-30] * 3)
            cq = cylinder_q(q, zero, a, zero, case)
            return [c - x for c, x in zip(cq, h)]
        r0 = r(q)
        j = []
        for k in range(3):
            qp = list(q); qm = list(q)
            qp[k] += 1e-7; qm[k] -= 1e-7
            rp, rm = r(qp), r(qm)
            j.append([(x - y) / 2e-7 for x, y in zip(rp, rm)])
        jm = [[j[c][r_] for c in range(3)] for r_ in range(3)]
        dq = solve3(jm, [-x for x in r0])
        q = [x + y for x, y in zip(q, dq)]
        if max(abs(x) for x in dq) < 1e-15:
            break
    return q


def main(case, summary_path, csv_path):
    rates = RATES[case]
    a_imp = ik(case)
    a0 = [x - r * APPROACH for x, r in zip(a_imp, rates)]
    drive = lambda t: ([x + r * t for x, r in zip(a0, rates)], list(rates))
    # Head-on face through the deflected edge at impact, against the edge's rigid-drive velocity.
    qs = balance(a_imp, case)
    _, k_s, _ = points(qs)
    jk = jac(lambda q: [points(q)[1]], qs)
    v = (sum(jk[j][0][0] * rates[j] for j in range(3)), sum(jk[j][0][1] * rates[j] for j in range(3)))
    n = (-v[0] / math.hypot(*v), -v[1] / math.hypot(*v))
    gap = lambda q: (points(q)[1][0] - k_s[0]) * n[0] + (points(q)[1][1] - k_s[1]) * n[1]

    def f(t, y):
        q, qd = y[:3], y[3:]
        a, ad = drive(t)
        m, h, _ = mass_and_bias(q, qd)
        qc = cylinder_q(q, qd, a, ad, case)
        qdd = solve3(m, [c - x for c, x in zip(qc, h)])
        return qd + qdd

    def rk4(t, y, dt):
        k1 = f(t, y)
        k2 = f(t + dt / 2, [a + dt / 2 * b for a, b in zip(y, k1)])
        k3 = f(t + dt / 2, [a + dt / 2 * b for a, b in zip(y, k2)])
        k4 = f(t + dt, [a + dt * b for a, b in zip(y, k3)])
        return [a + dt / 6 * (b + 2 * c + 2 * d + e) for a, b, c, d, e in zip(y, k1, k2, k3, k4)]

    y = balance(a0, case) + list(rates)
    t, step, impact, states = 0.0, 0, None, {}
    t_end = 0.03
    while t < t_end - 1e-12:
        y1 = rk4(t, y, DT)
        if impact is None and gap(y1[:3]) < 0:
            lo, hi = 0.0, DT
            for _ in range(60):
                mid = 0.5 * (lo + hi)
                if gap(rk4(t, y, mid)[:3]) > 0:
                    lo = mid
                else:
                    hi = mid
            yi = rk4(t, y, lo)
            q, qd = yi[:3], yi[3:]
            m, _, _ = mass_and_bias(q, qd)
            jk = jac(lambda q: [points(q)[1]], q)
            g = [jk[j][0][0] * n[0] + jk[j][0][1] * n[1] for j in range(3)]
            vn = sum(a * b for a, b in zip(g, qd))
            minv_g = solve3(m, g)
            m_eff = 1.0 / sum(a * b for a, b in zip(g, minv_g))
            p = -(1 + RESTITUTION) * m_eff * vn
            qd_after = [a + b * p for a, b in zip(qd, minv_g)]
            impact = dict(t=t + lo, vn=vn, impulse=p, lost=0.5 * (1 - RESTITUTION**2) * m_eff * vn * vn,
                          jump=[a - b for a, b in zip(qd_after, qd)])
            y = rk4(t + lo, q + qd_after, DT - lo)
        else:
            y = y1
        step += 1
        t = step * DT
        if step % 500 == 0:
            states[round(t, 9)] = [yd - r for yd, r in zip(y[3:], rates)]

    summary = json.load(open(summary_path))
    kop = summary["impacts"][0]
    rows = {round(float(r["t_s"]), 9): r for r in csv.DictReader(open(csv_path)) if r["phase"] == "step"}
    checks = []

    def close(what, mine, theirs, tol):
        err = abs(mine - theirs)
        checks.append((what, mine, theirs, err, err <= tol))

    close("impact time [s]", impact["t"], kop["t_s"], 1e-7)
    # docs/model.md asks for agreement to a fraction of a percent; the two agree far closer, so hold them to 1e-6.
    rel = lambda x: 1e-6 * abs(x)
    close("v_n before [m/s]", impact["vn"], kop["vn_before_m_per_s"], rel(impact["vn"]))
    close("impulse [N s]", impact["impulse"], kop["impulse_n_s"], rel(impact["impulse"]))
    close("energy lost [J]", impact["lost"], kop["energy_lost_j"], rel(impact["lost"]))
    scale = max(abs(x) for x in impact["jump"])
    for i, name in enumerate(("boom", "arm", "bucket")):
        close(f"phidot jump {name} [rad/s]", impact["jump"][i], kop["phidot_jump_rad_per_s"][i], 1e-6 * scale)
    for t_s, phid in sorted(states.items()):
        row = rows[t_s]
        for i in range(3):
            close(f"phidot{i + 1} at {t_s:.3f} s [rad/s]", phid[i], float(row[f"phidot{i + 1}_rad_per_s"]), 1e-6 * scale)
    failed = 0
    for what, mine, theirs, err, ok in checks:
        print(f"{'ok ' if ok else 'BAD'} case {case} {what:<32} independent {mine:+.9e}  koparka {theirs:+.9e}  diff {err:.2e}")
        failed += not ok
    print(f"{len(checks) - failed} passed, {failed} failed")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:4]))

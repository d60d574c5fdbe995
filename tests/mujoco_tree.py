#!/usr/bin/env python3
"""An independent check of koparka's rigid-body dynamics against MuJoCo, and MuJoCo's step rate on
the same tree.

The Rust side writes a JSON description of a kinematic tree of 1-DOF revolute/prismatic joints
together with its own joint-space quantities at a set of states; this script builds the same tree
in MJCF, evaluates it with MuJoCo and compares. Input (all lengths m, masses kg, SI throughout):

    {"gravity_m_per_s2": [gx, gy, gz],
     "bodies": [{"name": str, "parent": null | index of an earlier body,
                 "translation_m": [3], "quaternion_wxyz": [4],   # joint frame in the parent's body frame
                 "joint": "revolute" | "prismatic", "axis": [3],  # unit axis in the body's own frame
                 "mass_kg": m, "com_m": [3], "inertia_kg_m2": [[3]x3],  # about the com, body frame
                 "spring": {"stiffness": k, "damping": c, "reference": q0}},  # optional, rate only
                ...],
     "points": [{"body": i, "point_m": [3]}],                    # optional
     "states": [{"q": [N], "qdot": [N], "mass_matrix": [[N]xN], "bias": [N],
                 "point_world_m": [[3] per point], "jacobians": [[[N]x3] per point]}, ...],
     "supports": [{"body": i, "point_m": [3], "stiffness": c, "damping": d}]}  # optional, rate only

A body's frame is its joint frame moved by its joint (revolute: rotation by q about `axis` through
the joint frame's origin; prismatic: translation by q along `axis`); bias is h(q, q̇) = C q̇ + g with
M q̈ + h = τ, i.e. MuJoCo's qfrc_bias.

Usage:
    python3 tests/mujoco_tree.py check FILE.json [--tol 1e-10]
        For each state: M (mj_fullM), bias (qfrc_bias), each point's world position (body
        xpos/xmat) and 3xN linear Jacobian (mj_jac) against ours. A quantity passes when its max
        abs difference <= tol * max(1, largest |entry| of MuJoCo's value). Exit 0 all pass,
        1 some fail (the state, quantity and entry are named), 2 bad or unsupported input.
    python3 tests/mujoco_tree.py rate FILE.json [--steps 200000] [--dt 1e-5]
        RK4 at dt from the first state, with the joint springs/dampers and the supports, through
        MuJoCo's C rollout (no Python per step); prints `mujoco_rk4_steps_per_s <number>`.

Massless bodies (mass 0 and inertia all zero). MuJoCo refuses moving bodies without mass, so a
chain of massless bodies, each with exactly one child, is merged with the first massive body below
it into one MuJoCo body carrying all their joints. This is exact, not an approximation: MuJoCo
moves a body's frame F by its joints in order, F <- F G_k, with each joint's pos/axis read in the
frame left by the joints before it. For the chain T_1 J_1 T_2 J_2 ... T_n J_n (T placements, J
joint motions) put the body at T_1 T_2 ... T_n and give joint k the motion
G_k = S_k^-1 J_k S_k with S_k = T_{k+1} ... T_n: a conjugated rotation is a rotation of the same
angle about axis R_S^T u through anchor S^-1(0) (and a conjugated slide a slide along R_S^T u), and
the product telescopes back to the chain. Points on a merged massless body are handled exactly too
(its frame is recovered from the MuJoCo body's by undoing the later joints; its Jacobian is mj_jac's
with the later joints' columns zeroed, since mj_jac's column for a joint is axis x (p - anchor) or
axis and does not depend on what comes after it). Not supported (exit 2): a massless body with no
child or with several children (no exact MuJoCo equivalent; its children would have to hang off a
frame that MuJoCo does not have), and supports on a merged massless body (rate mode).
"""

import argparse
import json
import math
import sys
import time

import mujoco
import numpy as np


class BadInput(Exception):
    pass


# ----------------------------------------------------------------------------- input

def _num(v, where):
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise BadInput(f"{where}: expected a finite number, got {v!r}")
    return float(v)


def _vec(v, n, where):
    if not isinstance(v, list) or len(v) != n:
        raise BadInput(f"{where}: expected a list of {n} numbers, got {v!r}")
    return np.array([_num(x, f"{where}[{i}]") for i, x in enumerate(v)])


def _mat(v, r, c, where):
    if not isinstance(v, list) or len(v) != r:
        raise BadInput(f"{where}: expected {r} rows of {c} numbers")
    return np.array([_vec(row, c, f"{where}[{i}]") for i, row in enumerate(v)])


def _key(d, k, where):
    if not isinstance(d, dict):
        raise BadInput(f"{where}: expected an object")
    if k not in d:
        raise BadInput(f"{where}: missing key '{k}'")
    return d[k]


def _index(v, n, where):
    if isinstance(v, bool) or not isinstance(v, int) or not 0 <= v < n:
        raise BadInput(f"{where}: expected a body index in 0..{n - 1}, got {v!r}")
    return v


def parse(doc, need_reference):
    """The tree and states, checked. need_reference: the states must carry our quantities (check)."""
    g = _vec(_key(doc, "gravity_m_per_s2", "top level"), 3, "gravity_m_per_s2")
    raw = _key(doc, "bodies", "top level")
    if not isinstance(raw, list) or not raw:
        raise BadInput("bodies: expected a non-empty list")
    bodies = []
    for i, b in enumerate(raw):
        w = f"bodies[{i}]"
        p = _key(b, "parent", w)
        if p is not None and (isinstance(p, bool) or not isinstance(p, int) or not 0 <= p < i):
            raise BadInput(f"{w}.parent: expected null or the index of an earlier body, got {p!r}")
        quat = _vec(_key(b, "quaternion_wxyz", w), 4, f"{w}.quaternion_wxyz")
        axis = _vec(_key(b, "axis", w), 3, f"{w}.axis")
        # MuJoCo normalizes both; a non-unit one here would mean the two sides model different trees
        if abs(np.linalg.norm(quat) - 1) > 1e-9:
            raise BadInput(f"{w}.quaternion_wxyz: not a unit quaternion (norm {float(np.linalg.norm(quat))!r})")
        if abs(np.linalg.norm(axis) - 1) > 1e-9:
            raise BadInput(f"{w}.axis: not a unit vector (norm {float(np.linalg.norm(axis))!r})")
        joint = _key(b, "joint", w)
        if joint not in ("revolute", "prismatic"):
            raise BadInput(f"{w}.joint: expected 'revolute' or 'prismatic', got {joint!r}")
        inertia = _mat(_key(b, "inertia_kg_m2", w), 3, 3, f"{w}.inertia_kg_m2")
        if np.max(np.abs(inertia - inertia.T)) > 1e-12 * max(1.0, np.max(np.abs(inertia))):
            raise BadInput(f"{w}.inertia_kg_m2: not symmetric")
        mass = _num(_key(b, "mass_kg", w), f"{w}.mass_kg")
        if mass < 0:
            raise BadInput(f"{w}.mass_kg: negative")
        spring = b.get("spring")
        if spring is not None:
            spring = {k: _num(_key(spring, k, f"{w}.spring"), f"{w}.spring.{k}") for k in ("stiffness", "damping", "reference")}
        bodies.append({
            "name": str(_key(b, "name", w)), "parent": p,
            "t": _vec(_key(b, "translation_m", w), 3, f"{w}.translation_m"), "quat": quat,
            "joint": joint, "axis": axis, "mass": mass,
            "com": _vec(_key(b, "com_m", w), 3, f"{w}.com_m"), "inertia": inertia, "spring": spring,
        })
    n = len(bodies)
    points = []
    for j, pt in enumerate(doc.get("points", [])):
        w = f"points[{j}]"
        points.append((_index(_key(pt, "body", w), n, f"{w}.body"), _vec(_key(pt, "point_m", w), 3, f"{w}.point_m")))
    supports = []
    for j, s in enumerate(doc.get("supports", [])):
        w = f"supports[{j}]"
        supports.append({
            "body": _index(_key(s, "body", w), n, f"{w}.body"), "point": _vec(_key(s, "point_m", w), 3, f"{w}.point_m"),
            "stiffness": _num(_key(s, "stiffness", w), f"{w}.stiffness"), "damping": _num(_key(s, "damping", w), f"{w}.damping"),
        })
    raw_states = _key(doc, "states", "top level")
    if not isinstance(raw_states, list) or not raw_states:
        raise BadInput("states: expected a non-empty list (at least 1 state)")
    states = []
    for k, s in enumerate(raw_states):
        w = f"states[{k}]"
        st = {"q": _vec(_key(s, "q", w), n, f"{w}.q"), "qdot": _vec(_key(s, "qdot", w), n, f"{w}.qdot")}
        if need_reference:
            st["mass_matrix"] = _mat(_key(s, "mass_matrix", w), n, n, f"{w}.mass_matrix")
            st["bias"] = _vec(_key(s, "bias", w), n, f"{w}.bias")
            pw = _key(s, "point_world_m", w)
            jac = _key(s, "jacobians", w)
            if not isinstance(pw, list) or len(pw) != len(points):
                raise BadInput(f"{w}.point_world_m: expected one entry per point ({len(points)})")
            if not isinstance(jac, list) or len(jac) != len(points):
                raise BadInput(f"{w}.jacobians: expected one entry per point ({len(points)})")
            st["point_world_m"] = [_vec(p, 3, f"{w}.point_world_m[{j}]") for j, p in enumerate(pw)]
            st["jacobians"] = [_mat(J, 3, n, f"{w}.jacobians[{j}]") for j, J in enumerate(jac)]
        states.append(st)
    return {"gravity": g, "bodies": bodies, "points": points, "supports": supports, "states": states}


# ----------------------------------------------------------------------------- rigid transforms

def quat_mul(a, b):
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return np.array([aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw])


def quat_mat(q):
    q = q / np.linalg.norm(q)
    w, x, y, z = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def axis_angle_mat(u, a):
    k = np.array([[0, -u[2], u[1]], [u[2], 0, -u[0]], [-u[1], u[0], 0]])
    return np.eye(3) + math.sin(a) * k + (1 - math.cos(a)) * (k @ k)


def joint_motion(body, q):
    """(R, p) of the body frame in its joint frame."""
    if body["joint"] == "revolute":
        return axis_angle_mat(body["axis"], q), np.zeros(3)
    return np.eye(3), body["axis"] * q


def compose(a, b):
    return a[0] @ b[0], a[0] @ b[1] + a[1]


# ----------------------------------------------------------------------------- MJCF

def massless(b):
    return b["mass"] == 0.0 and not np.any(b["inertia"])


def groups(bodies):
    """Merge each chain of massless single-child bodies into the massive body below it.

    Returns (groups, owner): groups is a list of lists of body indices (parent-to-child order, the
    last one carries the mass), owner[i] = (group index, position in its group)."""
    n = len(bodies)
    children = [[] for _ in range(n)]
    for i, b in enumerate(bodies):
        if b["parent"] is not None:
            children[b["parent"]].append(i)
    for i, b in enumerate(bodies):
        if massless(b) and len(children[i]) != 1:
            raise BadInput(
                f"bodies[{i}] ('{b['name']}') is massless with {len(children[i])} children: MuJoCo has no exact "
                "equivalent (only a massless body with exactly one child can be merged into that child)")
    out, owner = [], {}
    for i, b in enumerate(bodies):
        p = b["parent"]
        if p is not None and massless(bodies[p]):
            continue  # starts no group: it continues its parent's chain
        chain = [i]
        while massless(bodies[chain[-1]]):
            chain.append(children[chain[-1]][0])
        for k, j in enumerate(chain):
            owner[j] = (len(out), k)
        out.append(chain)
    return out, owner


def f(x):
    return repr(float(x))


def vs(v):
    return " ".join(f(x) for x in v)


def group_xml(bodies, chain, with_springs):
    """The attributes of one MuJoCo body and its joints for a chain T_1 J_1 ... T_n J_n."""
    if len(chain) == 1:
        # the common case: the JSON's numbers verbatim
        b = bodies[chain[0]]
        pos, quat, joints = b["t"], b["quat"], [(chain[0], np.zeros(3), b["axis"])]
    else:
        quat = np.array([1.0, 0.0, 0.0, 0.0])
        pos = np.zeros(3)
        R = np.eye(3)
        for j in chain:  # X0 = T_1 T_2 ... T_n
            pos = pos + R @ bodies[j]["t"]
            quat = quat_mul(quat, bodies[j]["quat"])
            R = quat_mat(quat)
        joints = []
        for k, j in enumerate(chain):
            # S_k = T_{k+1} ... T_n; joint k's anchor S_k^-1(0) = -R_S^T p_S, axis R_S^T u
            RS, pS = np.eye(3), np.zeros(3)
            for jj in chain[k + 1:]:
                RS, pS = compose((RS, pS), (quat_mat(bodies[jj]["quat"]), bodies[jj]["t"]))
            joints.append((j, -RS.T @ pS, RS.T @ bodies[j]["axis"]))
    s = f'<body name="g{chain[-1]}" pos="{vs(pos)}" quat="{vs(quat)}">'
    for j, anchor, axis in joints:
        b = bodies[j]
        kind = "hinge" if b["joint"] == "revolute" else "slide"
        extra = ""
        if with_springs and b["spring"]:
            sp = b["spring"]
            extra = f' stiffness="{f(sp["stiffness"])}" damping="{f(sp["damping"])}" springref="{f(sp["reference"])}"'
        s += f'<joint name="j{j}" type="{kind}" pos="{vs(anchor)}" axis="{vs(axis)}" ref="0"{extra}/>'
    m = bodies[chain[-1]]
    I = m["inertia"]
    s += (f'<inertial pos="{vs(m["com"])}" mass="{f(m["mass"])}" '
          f'fullinertia="{vs([I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]])}"/>')
    return s


SPHERE_RADIUS = 0.01
# Impedance of the support contacts: MuJoCo's smallest (mjMINIMP). See mjcf() for why.
SUPPORT_IMP = 1e-4


def mjcf(tree, dt=None, rate=False):
    bodies = tree["bodies"]
    gs, owner = groups(bodies)
    group_of_body = {}
    kids = {None: []}
    for gi, chain in enumerate(gs):
        kids[gi] = []
        p = bodies[chain[0]]["parent"]
        kids[None if p is None else owner[p][0]].append(gi)
        group_of_body[chain[-1]] = gi
    sup_geoms = {}
    for si, s in enumerate(tree["supports"] if rate else []):
        gi, k = owner[s["body"]]
        if k != len(gs[gi]) - 1:
            raise BadInput(f"supports[{si}]: on massless body {s['body']}, which is merged into body "
                           f"{gs[gi][-1]}; a contact sphere cannot be placed on a frame MuJoCo does not have")
        sup_geoms.setdefault(gi, []).append((si, s))

    def emit(gi):
        s = group_xml(bodies, gs[gi], rate)
        for si, sp in sup_geoms.get(gi, []):
            s += (f'<geom name="s{si}" type="sphere" size="{f(SPHERE_RADIUS)}" pos="{vs(sp["point"])}" '
                  'contype="0" conaffinity="0"/>')
        for c in kids[gi]:
            s += emit(c)
        return s + "</body>"

    world = "".join(emit(gi) for gi in kids[None])
    opt = f'<option gravity="{vs(tree["gravity"])}"'
    if rate:
        opt += f' timestep="{f(dt)}" integrator="RK4"'
    opt += "/>"
    contact = ""
    if rate and tree["supports"]:
        # The ground y = 0 as a plane whose normal (its z) is world +y. The spheres' centres are
        # the support points and the plane sits one radius below y = 0, so the contact distance is
        # exactly the support point's height y. Collisions only through the explicit pairs (all
        # contype/conaffinity 0), so supports never touch each other, frictionless (condim 1).
        world = (f'<geom name="ground" type="plane" size="0 0 1" pos="0 {f(-SPHERE_RADIUS)} 0" zaxis="0 1 0" '
                 'contype="0" conaffinity="0"/>' + world)
        # solref/solimp are placeholders: set on the compiled model in rate(), where the pairs'
        # constraint inverse-weights are known.
        contact = "<contact>" + "".join(
            f'<pair geom1="ground" geom2="s{si}" condim="1" solref="-1 -1" '
            f'solimp="{SUPPORT_IMP} {SUPPORT_IMP} 0.001 0.5 2" margin="0" gap="0"/>'
            for si in range(len(tree["supports"]))) + "</contact>"
    xml = (f'<mujoco model="koparka_tree"><compiler angle="radian" inertiafromgeom="false" '
           f'boundmass="0" boundinertia="0" balanceinertia="false"/>{opt}'
           f"<worldbody>{world}</worldbody>{contact}</mujoco>")
    return xml, gs, owner


def build(tree, dt=None, rate=False):
    xml, gs, owner = mjcf(tree, dt, rate)
    try:
        model = mujoco.MjModel.from_xml_string(xml)
    except Exception as e:  # MuJoCo's compiler: e.g. an inertia that is not physical
        raise BadInput(f"MuJoCo refused the tree: {e}")
    n = len(tree["bodies"])
    qadr = np.array([model.joint(f"j{i}").qposadr[0] for i in range(n)])
    dadr = np.array([model.joint(f"j{i}").dofadr[0] for i in range(n)])
    bid = {gi: model.body(f"g{chain[-1]}").id for gi, chain in enumerate(gs)}
    return model, xml, gs, owner, qadr, dadr, bid


# ----------------------------------------------------------------------------- check

def mujoco_quantities(tree, model, data, gs, owner, qadr, dadr, bid, st):
    """MuJoCo's M, bias, point positions and Jacobians at one state, in the JSON's coordinate order."""
    bodies = tree["bodies"]
    data.qpos[qadr] = st["q"]
    data.qvel[dadr] = st["qdot"]
    mujoco.mj_forward(model, data)
    nv = model.nv
    full = np.zeros((nv, nv))
    mujoco.mj_fullM(model, data, full)
    M = full[np.ix_(dadr, dadr)]
    bias = data.qfrc_bias[dadr].copy()
    pos, jac = [], []
    for bi, pt in tree["points"]:
        gi, k = owner[bi]
        chain = gs[gi]
        b = bid[gi]
        R, p = data.xmat[b].reshape(3, 3).copy(), data.xpos[b].copy()
        local = pt
        if k != len(chain) - 1:
            # body bi is a merged massless body: its frame is the MuJoCo body's with the chain's
            # later placements and joints undone, B_k = B_n (T_{k+1} J_{k+1} ... T_n J_n)^-1
            L = (np.eye(3), np.zeros(3))
            for j in chain[k + 1:]:
                L = compose(L, (quat_mat(bodies[j]["quat"]), bodies[j]["t"]))
                L = compose(L, joint_motion(bodies[j], st["q"][j]))
            local = L[0].T @ (pt - L[1])
        w = p + R @ local
        J = np.zeros((3, nv))
        mujoco.mj_jac(model, data, J, None, w, b)
        for j in chain[k + 1:]:
            J[:, dadr[j]] = 0.0  # the point does not move with joints below its body
        pos.append(w)
        jac.append(J[:, dadr])
    return M, bias, pos, jac


def check(tree, tol):
    model, _, gs, owner, qadr, dadr, bid = build(tree)
    data = mujoco.MjData(model)
    names = ["mass_matrix", "bias", "point_world_m", "jacobians"]
    worst = {k: (0.0, None) for k in names}
    fails = {}
    for si, st in enumerate(tree["states"]):
        M, bias, pos, jac = mujoco_quantities(tree, model, data, gs, owner, qadr, dadr, bid, st)
        pairs = [("mass_matrix", None, st["mass_matrix"], M), ("bias", None, st["bias"], bias)]
        pairs += [("point_world_m", j, st["point_world_m"][j], pos[j]) for j in range(len(pos))]
        pairs += [("jacobians", j, st["jacobians"][j], jac[j]) for j in range(len(jac))]
        for name, j, ours, theirs in pairs:
            scale = max(1.0, float(np.max(np.abs(theirs))))
            diff = np.abs(ours - theirs)
            e = tuple(int(x) for x in np.unravel_index(int(np.argmax(diff)), diff.shape))
            rel = float(diff[e]) / scale
            where = f"state {si}" + (f", point {j}" if j is not None else "") + ", entry " + "".join(f"[{x}]" for x in e)
            info = (rel, where, float(ours[e]), float(theirs[e]), scale)
            if worst[name][1] is None or rel > worst[name][0]:
                worst[name] = info
            if rel > tol and (name not in fails or rel > fails[name][0]):
                fails[name] = info
    ns = len(tree["states"])
    for name in names:
        if name in ("point_world_m", "jacobians") and not tree["points"]:
            print(f"{name:14s} no points")
            continue
        rel, where = worst[name][0], worst[name][1]
        print(f"{name:14s} worst relative error {rel:.3e} ({where}) over {ns} states: {'FAIL' if name in fails else 'ok'}")
    if fails:
        for name, (rel, where, ours, theirs, scale) in fails.items():
            print(f"FAIL {name} at {where}: ours {ours!r}, MuJoCo {theirs!r}, |diff| / scale = {rel:.3e} > tol {tol:g} "
                  f"(scale {scale:.6g})", file=sys.stderr)
        return 1
    print(f"all {ns} states agree with MuJoCo {mujoco.__version__} within tol {tol:g}")
    return 0


# ----------------------------------------------------------------------------- rate

def rate_model(tree, dt):
    """The model for `rate`, with the supports' contact parameters set, and its data at the first state."""
    model, _, gs, owner, qadr, dadr, bid = build(tree, dt, rate=True)
    data = mujoco.MjData(model)
    st = tree["states"][0]
    data.qpos[qadr] = st["q"]
    data.qvel[dadr] = st["qdot"]
    # Supports: f = max(0, -c y - d ẏ) is what we want. A MuJoCo contact with direct solref
    # (-k, -b) and flat impedance imp solves (A + R) f = aref - a0 with aref = -(b/imp) v - (k/imp) y,
    # R = (1 - imp)/imp * dA (dA the contact's constant diagonal approximation, here the body's
    # translational body_invweight0) and A = J M^-1 J^T, then clips f >= 0. With imp at MuJoCo's
    # smallest (1e-4) R dominates A and f = -(k y + b v) / ((1 - imp) dA) + O(imp), so
    # k = c (1 - imp) dA, b = d (1 - imp) dA give the wanted spring-damper. What remains different:
    # relative terms of order imp * A / dA (the coupling of the supports through the tree's
    # inertia) and a force -imp/((1 - imp) dA) * a0, i.e. 1e-4 of the force that would cancel the
    # unconstrained normal acceleration; ẏ is the normal velocity of the support point; the force
    # comes from MuJoCo's constraint solver (Newton, to its tolerance), not from a formula. On the
    # self-test's excavator-like tree (4 supports under a 15 t body) the forces came out within
    # about 1e-3 relative of max(0, -c y - d ẏ).
    for si, s in enumerate(tree["supports"]):
        dA = model.body_invweight0[model.geom_bodyid[model.geom(f"s{si}").id], 0]  # (nbody, 2): translation, rotation
        model.pair_solref[si] = [-s["stiffness"] * (1 - SUPPORT_IMP) * dA, -s["damping"] * (1 - SUPPORT_IMP) * dA]
    mujoco.mj_forward(model, data)
    return model, data


def rate(tree, steps, dt):
    from mujoco import rollout

    model, data = rate_model(tree, dt)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state = np.empty(mujoco.mj_stateSize(model, spec))
    mujoco.mj_getState(model, data, state, spec)
    best = math.inf
    for _ in range(3):  # best of 3, as benches/mujoco_compare.py
        t = time.perf_counter()
        out, _ = rollout.rollout(model, data, state[None, :], nstep=steps)
        best = min(best, time.perf_counter() - t)
    if not np.all(np.isfinite(out)):
        print("warning: MuJoCo's rollout diverged (non-finite state)", file=sys.stderr)
    return steps / best


# ----------------------------------------------------------------------------- main

def main():
    p = argparse.ArgumentParser(description="Check a kinematic tree's dynamics against MuJoCo, or time MuJoCo on it.")
    sub = p.add_subparsers(dest="mode", required=True)
    c = sub.add_parser("check")
    c.add_argument("file")
    c.add_argument("--tol", type=float, default=1e-10)
    r = sub.add_parser("rate")
    r.add_argument("file")
    r.add_argument("--steps", type=int, default=200_000)
    r.add_argument("--dt", type=float, default=1e-5)
    args = p.parse_args()
    try:
        with open(args.file) as fh:
            doc = json.load(fh)
        tree = parse(doc, need_reference=args.mode == "check")
        if args.mode == "check":
            return check(tree, args.tol)
        print(f"mujoco_rk4_steps_per_s {rate(tree, args.steps, args.dt):.1f}")
        return 0
    except (OSError, json.JSONDecodeError) as e:
        print(f"bad input: cannot read {args.file}: {e}", file=sys.stderr)
        return 2
    except BadInput as e:
        print(f"bad input: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())

#!/usr/bin/env python3
"""Independent forward-kinematics reference for URDF files (numpy + xml.etree only).

Used by meta's Rust tests to check the URDF importer: the importer's tip pose for each
configuration of a committed CSV must agree with this script to 1e-9 mm.

What it does
------------
1. Parses a URDF: only the direct <link> and <joint> children of <robot> are read
   (<joint> elements nested in <transmission>, <ros2_control>, <gazebo> are not joints);
   <inertial>, <visual>, <collision>, <material>, <dynamics>, <calibration>,
   <safety_controller> are ignored.
2. Finds the chain --base -> --tip by walking parent joints upward from the tip until
   --base is reached; an error if --base is not an ancestor of --tip.  Side branches and
   links beyond the tip play no part.
3. Forward kinematics, for each joint on the chain from base to tip:
       T = T * Trans(origin xyz) * Rz(yaw) * Ry(pitch) * Rx(roll) * Motion(q)
   - URDF rpy convention: fixed-axis (extrinsic) roll about X, then pitch about Y, then
     yaw about Z, i.e. R = Rz(yaw) Ry(pitch) Rx(roll).
   - a missing <origin>, or a missing xyz / rpy attribute of it, means zeros.
   - Motion(q): revolute / continuous: rotation by q rad about the joint axis (<axis xyz>,
     default "1 0 0" when <axis> is missing, normalized to unit length; the axis is in the
     joint frame, i.e. after the origin transform), by Rodrigues' formula;
     prismatic: translation by q m along the unit axis; fixed: identity (its <axis>, if
     any, is ignored: several real URDFs put axis="0 0 0" on fixed joints).
   - floating / planar joints on the chain, mimic joints on the chain, and zero-length
     axes of movable joints are errors (this reference has no meaning for them).
   Positions are output in mm (m * 1000); rotations are the tip frame's axes in the base
   frame, row-major (r11 r12 r13 r21 ... r33).
4. Random configurations (--random N --seed S): q = rng.uniform(lower, upper, size=(N, n))
   with rng = numpy.random.default_rng(S), one column per movable joint in chain order,
   lower / upper from <limit> (revolute, prismatic; a missing attribute is 0 as in the
   URDF spec) or -pi .. pi for continuous joints.

CSV format (--out): one header line, the movable joints' URDF names in chain order
(values in rad for revolute / continuous, m for prismatic), then
x_mm,y_mm,z_mm,r11,r12,r13,r21,r22,r23,r31,r32,r33; numbers printed with repr() (the
shortest decimal that reads back to the same double, at most 17 significant digits);
LF line ends.

Regenerate the committed tables (from the repository root):
    python3 tests/reference/urdf_fk.py tests/data/urdf/test_arm.urdf --base world --tip tool0 \
        --random 60 --seed 7 --out tests/data/urdf/test_arm_fk.csv
    python3 tests/reference/urdf_fk.py data/raw/tiago-pro/tiago_pro.urdf --base base_footprint \
        --tip gripper_right_pal_atc_base_link --random 40 --seed 11 --out tests/data/urdf/tiago_pro_fk.csv

Other uses:
    python3 tests/reference/urdf_fk.py URDF --base B --tip T            # chain + pose at q = 0
    python3 tests/reference/urdf_fk.py URDF --base B --tip T --q 0.1,0.2,...   # pose at q
    python3 tests/reference/urdf_fk.py URDF --base B --tip T --check    # sanity checks:
        orthonormality of the rotations (1e-12), and finite differences of the tip
        position for every movable joint against the transformed axis (prismatic: the tip
        moves along R_joint * axis; revolute: velocity = w x (p_tip - p_joint)).
"""
import argparse
import math
import sys
import xml.etree.ElementTree as ET

import numpy as np

MOVABLE = ("revolute", "continuous", "prismatic")


def fail(msg):
    sys.exit("urdf_fk: error: " + msg)


def floats(text, n, what):
    """Parse n whitespace-separated floats from an attribute value."""
    parts = text.split()
    if len(parts) != n:
        fail("%s: expected %d numbers, got %r" % (what, n, text))
    try:
        return np.array([float(p) for p in parts])
    except ValueError:
        fail("%s: not a number in %r" % (what, text))


def rot_x(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rpy_matrix(roll, pitch, yaw):
    """URDF convention: R = Rz(yaw) Ry(pitch) Rx(roll)."""
    return rot_z(yaw) @ rot_y(pitch) @ rot_x(roll)


def axis_angle(k, q):
    """Rodrigues: rotation by q about the unit vector k."""
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + math.sin(q) * K + (1.0 - math.cos(q)) * (K @ K)


def homog(R=None, p=None):
    T = np.eye(4)
    if R is not None:
        T[:3, :3] = R
    if p is not None:
        T[:3, 3] = p
    return T


class Joint:
    def __init__(self, el):
        self.name = el.get("name")
        self.type = el.get("type")
        if not self.name or not self.type:
            fail("a <joint> without name or type")
        par, chi = el.find("parent"), el.find("child")
        if par is None or chi is None or not par.get("link") or not chi.get("link"):
            fail("joint %s: missing <parent link> or <child link>" % self.name)
        self.parent, self.child = par.get("link"), chi.get("link")
        org = el.find("origin")
        self.has_origin = org is not None
        xyz = org.get("xyz") if org is not None else None
        rpy = org.get("rpy") if org is not None else None
        self.xyz = floats(xyz, 3, self.name + " origin xyz") if xyz is not None else np.zeros(3)
        self.rpy = floats(rpy, 3, self.name + " origin rpy") if rpy is not None else np.zeros(3)
        ax = el.find("axis")
        self.has_axis = ax is not None and ax.get("xyz") is not None
        self.axis_raw = floats(ax.get("xyz"), 3, self.name + " axis") if self.has_axis else np.array([1.0, 0.0, 0.0])
        self.axis = None
        if self.type in MOVABLE:
            nrm = float(np.linalg.norm(self.axis_raw))
            if nrm == 0.0:
                fail("joint %s: zero-length axis" % self.name)
            self.axis = self.axis_raw / nrm
        lim = el.find("limit")
        self.lower = float(lim.get("lower", "0")) if lim is not None else None
        self.upper = float(lim.get("upper", "0")) if lim is not None else None
        self.mimic = el.find("mimic") is not None
        # fixed-part transform: Trans(xyz) * Rz(yaw) Ry(pitch) Rx(roll)
        self.origin = homog(rpy_matrix(*self.rpy), self.xyz)

    def motion(self, q):
        if self.type in ("revolute", "continuous"):
            return homog(R=axis_angle(self.axis, q))
        if self.type == "prismatic":
            return homog(p=q * self.axis)
        return np.eye(4)

    def limits(self):
        if self.type == "continuous":
            return -math.pi, math.pi
        if self.lower is None:
            fail("joint %s (%s): no <limit>" % (self.name, self.type))
        return self.lower, self.upper


def load(path):
    root = ET.parse(path).getroot()
    if root.tag != "robot":
        fail("%s: root element is <%s>, not <robot>" % (path, root.tag))
    links = set()
    for l in root.findall("link"):          # direct children only
        n = l.get("name")
        if n in links:
            fail("duplicate link %s" % n)
        links.add(n)
    by_child, names = {}, set()
    for el in root.findall("joint"):        # direct children only: not transmission/ros2_control joints
        j = Joint(el)
        if j.name in names:
            fail("duplicate joint %s" % j.name)
        names.add(j.name)
        if j.child in by_child:
            fail("link %s is the child of two joints (%s, %s)" % (j.child, by_child[j.child].name, j.name))
        by_child[j.child] = j
    return links, by_child


def chain(links, by_child, base, tip):
    for n in (base, tip):
        if n not in links:
            fail("no link named %s" % n)
    out, link, seen = [], tip, set()
    while link != base:
        if link in seen:
            fail("cycle at link %s" % link)
        seen.add(link)
        j = by_child.get(link)
        if j is None:
            fail("%s is not an ancestor of %s (reached root %s)" % (base, tip, link))
        out.append(j)
        link = j.parent
    out.reverse()
    for j in out:
        if j.type not in MOVABLE + ("fixed",):
            fail("joint %s on the chain has type %s" % (j.name, j.type))
        if j.mimic and j.type in MOVABLE:
            fail("mimic joint %s on the chain" % j.name)
    return out


def fk(joints, q, frames=False):
    """Tip transform (m) for movable-joint values q (chain order). With frames=True also
    return, per movable joint, the joint frame (after its origin, before its motion)."""
    T, k, jf = np.eye(4), 0, []
    for j in joints:
        T = T @ j.origin
        if j.type in MOVABLE:
            jf.append(T.copy())
            T = T @ j.motion(q[k])
            k += 1
    if k != len(q):
        fail("expected %d joint values, got %d" % (k, len(q)))
    return (T, jf) if frames else T


def row(T):
    return list(T[:3, 3] * 1000.0) + list(T[:3, :3].reshape(-1))


def header(movable):
    return [j.name for j in movable] + ["x_mm", "y_mm", "z_mm", "r11", "r12", "r13",
                                        "r21", "r22", "r23", "r31", "r32", "r33"]


def check(joints, movable, rng):
    """Sanity checks; returns the number of failures."""
    bad = 0
    lo = np.array([j.limits()[0] for j in movable])
    hi = np.array([j.limits()[1] for j in movable])
    Q = rng.uniform(lo, hi, size=(50, len(movable)))
    worst_orth, worst_fd = 0.0, 0.0
    for q in Q:
        T, jf = fk(joints, q, frames=True)
        R = T[:3, :3]
        e = max(np.abs(R.T @ R - np.eye(3)).max(), abs(np.linalg.det(R) - 1.0))
        worst_orth = max(worst_orth, e)
        for i, j in enumerate(movable):
            h = 1e-3

            def tip(dq):
                qq = q.copy()
                qq[i] += dq
                return fk(joints, qq)
            Tp, Tm, Tp2, Tm2 = tip(h), tip(-h), tip(2 * h), tip(-2 * h)
            # fourth-order central difference, mm per unit of q (rad or m)
            d = (8 * (Tp[:3, 3] - Tm[:3, 3]) - (Tp2[:3, 3] - Tm2[:3, 3])) * 1000.0 / (12 * h)
            w = jf[i][:3, :3] @ j.axis                       # axis in the base frame
            if j.type == "prismatic":
                want = w * 1000.0
                # the tip orientation must not change with a prismatic joint
                worst_orth = max(worst_orth, np.abs(Tp[:3, :3] - Tm[:3, :3]).max())
            else:
                want = np.cross(w, (T[:3, 3] - jf[i][:3, 3])) * 1000.0
            worst_fd = max(worst_fd, np.abs(d - want).max() / max(1.0, np.abs(want).max()))
    print("orthonormality / det / prismatic-rotation worst: %.3g" % worst_orth)
    print("finite-difference vs transformed axis, worst (relative): %.3g" % worst_fd)
    if worst_orth > 1e-12:
        print("FAIL: rotation not orthonormal to 1e-12")
        bad += 1
    if worst_fd > 1e-9:
        print("FAIL: finite differences disagree with the joint axes")
        bad += 1
    return bad


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("urdf")
    ap.add_argument("--base", required=True)
    ap.add_argument("--tip", required=True)
    ap.add_argument("--q", help="comma-separated movable-joint values, chain order")
    ap.add_argument("--random", type=int, metavar="N", help="N random configurations in the limits")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", help="CSV file to write (with --random)")
    ap.add_argument("--check", action="store_true", help="run the sanity checks")
    a = ap.parse_args()

    links, by_child = load(a.urdf)
    joints = chain(links, by_child, a.base, a.tip)
    movable = [j for j in joints if j.type in MOVABLE]

    if a.random is not None:
        rng = np.random.default_rng(a.seed)
        lo = np.array([j.limits()[0] for j in movable])
        hi = np.array([j.limits()[1] for j in movable])
        Q = rng.uniform(lo, hi, size=(a.random, len(movable)))
        lines = [",".join(header(movable))]
        for q in Q:
            vals = list(q) + row(fk(joints, q))
            lines.append(",".join(repr(float(v)) for v in vals))
        text = "\n".join(lines) + "\n"
        if a.out:
            with open(a.out, "w", encoding="utf-8", newline="\n") as f:
                f.write(text)
            print("wrote %s: %d configurations, %d movable joints" % (a.out, a.random, len(movable)))
        else:
            sys.stdout.write(text)
        return 0

    print("chain %s -> %s: %d joints, %d movable" % (a.base, a.tip, len(joints), len(movable)))
    for j in joints:
        extra = ""
        if j.type in MOVABLE:
            extra = " axis %s" % " ".join(repr(float(x)) for x in j.axis_raw)
            if not j.has_axis:
                extra += " (default)"
            if j.type != "continuous":
                extra += " limits %r..%r" % j.limits()
        print("  %-36s %-10s xyz %s rpy %s%s%s" % (
            j.name, j.type, " ".join(repr(float(x)) for x in j.xyz),
            " ".join(repr(float(x)) for x in j.rpy), "" if j.has_origin else " (no <origin>)", extra))
    q = np.zeros(len(movable)) if a.q is None else np.array([float(x) for x in a.q.split(",")])
    T = fk(joints, q)
    print("q =", ",".join(repr(float(x)) for x in q))
    print("tip position (mm):", " ".join(repr(float(x)) for x in T[:3, 3] * 1000.0))
    print("tip rotation (row-major):")
    for r in T[:3, :3]:
        print("  ", " ".join("%.17g" % x for x in r))
    if a.check:
        return 1 if check(joints, movable, np.random.default_rng(a.seed)) else 0
    return 0


if __name__ == "__main__":
    sys.exit(main())

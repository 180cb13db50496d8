# An independent reference for the UR10 of data/raw/ur10-ipa-b (Series B) on meta's
# own identify / verify split, for tests/cli_ur10.rs: scipy least_squares (MINPACK lm,
# numeric Jacobian), an independent numpy D-H chain, each position weighted as meta
# weighs it (its own std added in quadrature to the machine's sigma, 0.02 mm).
#   python3 tests/reference/ur10_split_reference.py   (numpy, scipy)
# Inputs: the table, and ur10_verify_lines.txt beside this file: the table lines (1 =
# the header) that meta's seeded split (dataset.toml: verify_fraction 0.33, seed 0)
# puts in the verify set. It is a partition of the data, not a result of meta's: with
# it both fits see the same poses. Output: ur10_reference.json beside this file.
import csv, json, os
import numpy as np
from scipy.optimize import least_squares

here = os.path.dirname(os.path.abspath(__file__))
table = os.path.join(here, "../../data/raw/ur10-ipa-b/measurements_joint_configurations.csv")
with open(table, encoding="utf-8", newline="") as f:
    r = csv.reader(f, delimiter=";")
    head = next(r)
    rows = [[float(x.replace(",", ".")) for x in line] for line in r]
A = np.array(rows)
h = {n: i for i, n in enumerate(head)}
joints = ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint", "wrist_3_joint"]
Q = A[:, [h[n] for n in joints]]
P = A[:, [h["measurement_x"], h["measurement_y"], h["measurement_z"]]]
S = A[:, [h["measurement_std_x"], h["measurement_std_y"], h["measurement_std_z"]]]
W = 1.0 / np.sqrt(S**2 + 0.02**2)
with open(os.path.join(here, "ur10_verify_lines.txt")) as f:
    verify_lines = {int(l) for l in f if l.strip()}
line_of = np.arange(len(A)) + 2  # data row i is table line i + 2
V = np.array([i for i in range(len(A)) if line_of[i] in verify_lines])
I = np.array([i for i in range(len(A)) if line_of[i] not in verify_lines])
assert len(V) == len(verify_lines), "every verify line is a data row"

# nominal UR10 (CB3) standard D-H, mm and rad; the tool point 93 mm along the flange z
d = [127.3, 0, 0, 163.941, 115.7, 92.2]
a = [0, -612.0, -572.3, 0, 0, 0]
al = np.radians([90, 0, 0, 90, -90, 0])


def dh(t, d, a, al):
    ct, st, ca, sa = np.cos(t), np.sin(t), np.cos(al), np.sin(al)
    z, o = np.zeros_like(t), np.ones_like(t)
    return np.stack(
        [
            np.stack([ct, -st * ca, st * sa, a * ct], -1),
            np.stack([st, ct * ca, -ct * sa, a * st], -1),
            np.stack([z, sa + z, ca + z, d + z], -1),
            np.stack([z, z, z, o], -1),
        ],
        -2,
    )


def rot(rx, ry, rz):
    cx, sx, cy, sy, cz, sz = np.cos(rx), np.sin(rx), np.cos(ry), np.sin(ry), np.cos(rz), np.sin(rz)
    Rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    Ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    Rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return Rx @ Ry @ Rz


def fk(x, Q, comp=None):
    base, dhp, tool = x[0:6], x[6:30].reshape(6, 4), x[30:33]
    T = np.broadcast_to(np.eye(4), (len(Q), 4, 4)).copy()
    for k in range(6):
        t = Q[:, k] + dhp[k, 0]
        if comp is not None:
            if k == 1:
                t = t + comp[0] * np.cos(Q[:, 1]) + comp[1] * np.cos(Q[:, 1] + Q[:, 2])
            if k == 2:
                t = t + comp[2] * np.cos(Q[:, 1] + Q[:, 2])
        T = T @ dh(t, dhp[k, 1] + 0 * t, dhp[k, 2] + 0 * t, dhp[k, 3] + 0 * t)
    p = (T[:, :3, :3] @ tool) + T[:, :3, 3]
    return p @ rot(*base[3:]).T + base[:3]


x0 = np.zeros(33)
x0[6:30] = np.column_stack([np.zeros(6), d, a, al]).ravel()
x0[30:33] = [0, 0, 93.0]
# the nominal model registered onto the identify poses (Kabsch): meta's "before"
pm = fk(x0, Q[I])
pc, mc = pm.mean(0), P[I].mean(0)
U, _, Vt = np.linalg.svd((pm - pc).T @ (P[I] - mc))
D = np.diag([1, 1, np.sign(np.linalg.det(Vt.T @ U.T))])
R = Vt.T @ D @ U.T
x0[3:6] = [np.arctan2(-R[1, 2], R[2, 2]), np.arcsin(R[0, 2]), np.arctan2(-R[0, 1], R[0, 0])]
x0[0:3] = mc - R @ pc
err = lambda x, idx, comp=None: np.linalg.norm(fk(x, Q[idx], comp) - P[idx], axis=1)
# and the tool point registered with it (least squares of the base and the tool alone)
reg = [0, 1, 2, 3, 4, 5, 30, 31, 32]


def registration(xr):
    x = x0.copy()
    x[reg] = xr
    return (fk(x, Q[I]) - P[I]).ravel()


x0[reg] = least_squares(registration, x0[reg], method="lm", xtol=1e-15, ftol=1e-15, gtol=1e-15).x
before = err(x0, V).mean()
# free: the base, the D-H parameters but d1, theta1 (the base's), d2, d3 (parallel
# axes) and the last link's (the tool's), and the tool point: 25
fixed = {6 + 0, 6 + 1, 6 + 4 + 1, 6 + 8 + 1, 6 + 20, 6 + 21, 6 + 22, 6 + 23}
free = [i for i in range(33) if i not in fixed]


def residual(xf, comp=False):
    x = x0.copy()
    x[free] = xf[: len(free)]
    c = xf[len(free) :] if comp else None
    return ((fk(x, Q[I], c) - P[I]) * W[I]).ravel()


tol = dict(method="lm", xtol=1e-15, ftol=1e-15, gtol=1e-15)
s = least_squares(residual, x0[free], **tol)
x = x0.copy()
x[free] = s.x
geometric = err(x, V).mean()
s2 = least_squares(lambda xf: residual(xf, True), np.concatenate([s.x, np.zeros(3)]), **tol)
x2 = x0.copy()
x2[free] = s2.x[: len(free)]
compliance = err(x2, V, s2.x[len(free) :]).mean()
out = {
    "identify_poses": int(len(I)),
    "verify_poses": int(len(V)),
    "before_verify_mean_mm": before,
    "geometric_verify_mean_mm": geometric,
    "compliance_verify_mean_mm": compliance,
    "geometric_reduced_chi2": float((s.fun**2).sum() / (len(s.fun) - len(free))),
}
with open(os.path.join(here, "ur10_reference.json"), "w") as f:
    json.dump(out, f, indent=2)
print(json.dumps(out, indent=2))

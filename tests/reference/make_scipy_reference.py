#!/usr/bin/env python3
"""Reference identification for meta's tests, made with an established solver.

An independent implementation of the compound5 chain (model.md: standard D-H links
0-1..5-6, Hayati-Mirmirani link 6-7, alpha2 = -90, L4 = 376.68) in numpy, 100 poses
drawn in the half strokes with the Table 3 identified values as the true machine and
the paper's sigmas as Gaussian noise on each pose component, fitted from nominal with
scipy.optimize.least_squares (MINPACK's Levenberg-Marquardt) on the sigma-weighted
residuals. Writes:
  scipy_poses.csv  the poses (axis values and measured pose)
  scipy_fit.json   identified values, standard deviations sqrt(diag((J'WJ)^-1)), chi2

Run from this folder:  python3 make_scipy_reference.py   (needs numpy, scipy)
"""
import json
import numpy as np
from scipy.optimize import least_squares

NAMES = ["alpha1", "theta1", "alpha2", "theta2", "alpha3", "theta3", "alpha4", "theta4",
         "alpha5", "theta5", "alpha6", "beta6", "L1", "L2", "L3", "L4"]
NOMINAL = np.array([90, 90, -90, 90, 90, 0, 90, 90, 90, 90, 0, 0, 205.51, 397.01, 1.81, 376.68], float)
TRUTH = np.array([90.0140, 90.0016, -89.9936, 90.0089, 89.9880, 0.1318, 90.0249, 89.9937, 89.9951,
                  90.1719, 0.063, -0.1432, 205.6519, 395.1598, 1.7646, 376.8609])
SIGMA = np.array([0.03, 0.07, 0.05, 0.0003, 0.0005, 0.0001])
D = np.pi / 180


def dh(theta, d, a, alpha):
    ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
    return np.array([[ct, -st * ca, st * sa, a * ct],
                     [st, ct * ca, -ct * sa, a * st],
                     [0, sa, ca, d],
                     [0, 0, 0, 1.0]])


def trans_z(d):
    t = np.eye(4)
    t[2, 3] = d
    return t


def rot_x(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])


def rot_y(b):
    c, s = np.cos(b), np.sin(b)
    return np.array([[c, 0, s, 0], [0, 1, 0, 0], [-s, 0, c, 0], [0, 0, 0, 1.0]])


def pose(p, q):
    al1, th1, al2, th2, al3, th3, al4, th4, al5, th5, al6, be6, l1, l2, l3, l4 = p
    X, Y, Z, A, B = q
    t = dh(0, 0, 0, -90 * D)
    t = t @ dh(th1 * D, Y + l2, 0, al1 * D)
    t = t @ dh(th2 * D, X - l3, 0, al2 * D)
    t = t @ dh(th3 * D, Z - l1 + l4, 0, al3 * D)
    t = t @ dh((th4 + A) * D, 0, l1, al4 * D)
    t = t @ dh((th5 + B) * D, -l2, l3, al5 * D)
    t = t @ trans_z(-l4) @ rot_x(al6 * D) @ rot_y(be6 * D)
    return np.concatenate([t[:3, 3], t[:3, 2]])


def main():
    rng = np.random.default_rng(20211)
    lo = np.array([-280, -640, -240, -7, -7.0])
    hi = np.zeros(5)
    hi[3:] = 7
    qs = np.round(rng.uniform(lo, hi, size=(100, 5)), 4)
    ys = np.array([pose(TRUTH, q) for q in qs]) + rng.normal(size=(100, 6)) * SIGMA

    def residuals(p):
        return ((ys - np.array([pose(p, q) for q in qs])) / SIGMA).ravel()

    res = least_squares(residuals, NOMINAL, method="lm", xtol=1e-15, ftol=1e-15, gtol=1e-15,
                        x_scale=np.where(np.arange(16) < 12, 1e-3, 1e-2))
    # covariance from a central-difference Jacobian of the weighted residuals
    J = np.empty((600, 16))
    for c in range(16):
        h = 1e-6 * (1 + abs(res.x[c]))
        e = np.zeros(16)
        e[c] = h
        J[:, c] = -(residuals(res.x + e) - residuals(res.x - e)) / (2 * h)
    cov = np.linalg.inv(J.T @ J)
    chi2 = float(residuals(res.x) @ residuals(res.x))

    with open("scipy_poses.csv", "w") as f:
        f.write("X,Y,Z,A,B,x,y,z,i,j,k\n")
        for q, y in zip(qs, ys):
            f.write(",".join(f"{v:.4f}" for v in q) + "," + ",".join(repr(float(v)) for v in y) + "\n")
    with open("scipy_fit.json", "w") as f:
        json.dump({
            "solver": "scipy.optimize.least_squares(method='lm')",
            "status": int(res.status),
            "message": res.message,
            "names": NAMES,
            "identified": [float(v) for v in res.x],
            "std": [float(v) for v in np.sqrt(np.diag(cov))],
            "chi2": chi2,
        }, f, indent=1)
    print(res.message, "chi2", chi2)


if __name__ == "__main__":
    main()

"""MINPACK's LM (scipy.optimize.least_squares(method="lm")) on the 27 NIST StRD
problems in tests/data/nist-strd, from both certified starts: the LRE (correct
significant digits) of the parameters (min over them), of their standard deviations,
and of the RSS, the bar tests/nist_strd.rs and the README set meta against.

    pip install numpy scipy && python3 tests/reference/nist_minpack.py
"""
import math
import pathlib

import numpy as np
from scipy.optimize import least_squares

HERE = pathlib.Path(__file__).resolve().parent.parent / "data" / "nist-strd"
PROBLEMS = [
    "Misra1a", "Chwirut2", "Chwirut1", "Lanczos3", "Gauss1", "Gauss2", "DanWood", "Misra1b", "Kirby2", "Hahn1",
    "Nelson", "MGH17", "Lanczos1", "Lanczos2", "Gauss3", "Misra1c", "Misra1d", "Roszman1", "ENSO", "MGH09",
    "Thurber", "BoxBOD", "Rat42", "MGH10", "Eckerle4", "Rat43", "Bennett5",
]


def model(name, b, x):
    x1 = x[0]
    if name in ("Misra1a", "BoxBOD"):
        return b[0] * (1 - np.exp(-b[1] * x1))
    if name in ("Chwirut1", "Chwirut2"):
        return np.exp(-b[0] * x1) / (b[1] + b[2] * x1)
    if name.startswith("Lanczos"):
        return b[0] * np.exp(-b[1] * x1) + b[2] * np.exp(-b[3] * x1) + b[4] * np.exp(-b[5] * x1)
    if name.startswith("Gauss"):
        return (b[0] * np.exp(-b[1] * x1) + b[2] * np.exp(-((x1 - b[3]) ** 2) / b[4] ** 2)
                + b[5] * np.exp(-((x1 - b[6]) ** 2) / b[7] ** 2))
    if name == "DanWood":
        return b[0] * x1 ** b[1]
    if name == "Misra1b":
        return b[0] * (1 - (1 + b[1] * x1 / 2) ** (-2))
    if name == "Kirby2":
        return (b[0] + b[1] * x1 + b[2] * x1 ** 2) / (1 + b[3] * x1 + b[4] * x1 ** 2)
    if name in ("Hahn1", "Thurber"):
        return ((b[0] + b[1] * x1 + b[2] * x1 ** 2 + b[3] * x1 ** 3)
                / (1 + b[4] * x1 + b[5] * x1 ** 2 + b[6] * x1 ** 3))
    if name == "Nelson":
        return b[0] - b[1] * x1 * np.exp(-b[2] * x[1])
    if name == "MGH17":
        return b[0] + b[1] * np.exp(-x1 * b[3]) + b[2] * np.exp(-x1 * b[4])
    if name == "Misra1c":
        return b[0] * (1 - (1 + 2 * b[1] * x1) ** (-0.5))
    if name == "Misra1d":
        return b[0] * b[1] * x1 * (1 + b[1] * x1) ** (-1)
    if name == "Roszman1":
        return b[0] - b[1] * x1 - np.arctan(b[2] / (x1 - b[3])) / np.pi
    if name == "ENSO":
        w = 2 * np.pi * x1
        return (b[0] + b[1] * np.cos(w / 12) + b[2] * np.sin(w / 12) + b[4] * np.cos(w / b[3])
                + b[5] * np.sin(w / b[3]) + b[7] * np.cos(w / b[6]) + b[8] * np.sin(w / b[6]))
    if name == "MGH09":
        return b[0] * (x1 ** 2 + x1 * b[1]) / (x1 ** 2 + x1 * b[2] + b[3])
    if name == "Rat42":
        return b[0] / (1 + np.exp(b[1] - b[2] * x1))
    if name == "MGH10":
        return b[0] * np.exp(b[1] / (x1 + b[2]))
    if name == "Eckerle4":
        return (b[0] / b[1]) * np.exp(-0.5 * ((x1 - b[2]) / b[1]) ** 2)
    if name == "Rat43":
        return b[0] / ((1 + np.exp(b[1] - b[2] * x1)) ** (1 / b[3]))
    if name == "Bennett5":
        return b[0] * (b[1] + x1) ** (-1 / b[2])
    raise ValueError(name)


def parse(name):
    lines = (HERE / f"{name}.dat").read_text().splitlines()
    s1, s2, cert, sd = [], [], [], []
    rss = None
    for line in lines:
        t = line.strip()
        if t.startswith("b") and "=" in t and t[1:t.index("=")].strip().isdigit():
            v = t[t.index("=") + 1:].split()
            if len(v) == 4:
                s1.append(float(v[0])); s2.append(float(v[1])); cert.append(float(v[2])); sd.append(float(v[3]))
        if t.startswith("Residual Sum of Squares:"):
            rss = float(t.split(":")[1])
    last = max(i for i, l in enumerate(lines) if l.startswith("Data:"))
    data = [list(map(float, l.split())) for l in lines[last + 1:] if l.split()]
    return s1, s2, cert, sd, rss, np.array(data)


def lre(c, t):
    if not math.isfinite(c):
        return 0.0
    rel = abs(c - t) / abs(t) if t != 0 else abs(c - t)
    return 11.0 if rel == 0 else max(0.0, min(11.0, -math.log10(rel)))


def main(tight):
    solved = [0, 0]
    opts = dict(ftol=1e-15, xtol=1e-15, gtol=1e-15, max_nfev=100000) if tight else {}
    print(f"scipy least_squares(method='lm'), {'ftol = xtol = gtol = 1e-15' if tight else 'default tolerances'}")
    print("| problem | start 1 | start 2 |\n|---|---|---|")
    for name in PROBLEMS:
        s1, s2, cert, sd, rss, data = parse(name)
        y = np.log(data[:, 0]) if name == "Nelson" else data[:, 0]
        x = data[:, 1:].T
        cells = []
        for k, start in enumerate((s1, s2)):
            try:
                r = least_squares(lambda b: y - model(name, b, x), start, method="lm", **opts)
                b, j, chi2 = r.x, r.jac, float(np.sum(r.fun ** 2))
                n, m = len(y), len(b)
                cov = np.linalg.inv(j.T @ j) * chi2 / (n - m)
                p = min(lre(c, t) for c, t in zip(b, cert))
                s = min(lre(math.sqrt(cov[i, i]), sd[i]) for i in range(m))
                q = lre(chi2, rss)
            except Exception:  # a start the solver cannot leave
                p = s = q = 0.0
            solved[k] += p >= 4
            cells.append(f"{p:.1f} / {s:.1f} (rss {q:.1f})")
        print(f"| {name} | {cells[0]} | {cells[1]} |")
    print(f"solved (parameters LRE >= 4): start 1 {solved[0]}, start 2 {solved[1]}")


if __name__ == "__main__":
    import warnings

    warnings.simplefilter("ignore")
    main(tight=False)
    main(tight=True)

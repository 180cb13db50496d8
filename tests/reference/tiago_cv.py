# An independent reference for automatic model selection on the real PAL TIAGo Pro right
# arm of data/raw/tiago-pro (three Qualisys sessions, see its README): numpy / scipy only,
# its own URDF chain, its own analytic Jacobian (checked against central differences) and
# pivoted QR, scipy least_squares (MINPACK lm).
#   python3 tests/reference/tiago_cv.py   (about 250 s of CPU in 2 processes: ~2.2 min on 2 free cores;
#                                          --quick: nominal QR order only, no sensitivity, ~1 min;
#                                          --oracle: adds a peeking forward selection, ~1 more min)
#
# Model (what meta uses): chain base_footprint -> gripper_right_pal_atc_base_link of
# tiago_pro.urdf, fixed joints folded into the next joint's origin (the fixed joints after
# arm_right_7 form a constant tail, 56.998 mm along z). Each joint k:
#     T <- T Trans(xyz_k + dxyz_k) Rz(yaw_k + dyaw_k) Ry(pitch_k + dpitch_k) Rx(roll_k + droll_k) M_k(q_k + off_k)
# with M_k the motion along / about the URDF unit axis (arm_right_6 turns about -z).
# Parameter vector (68), units mm and deg:
#   0-5   base: world <- base_footprint, T = Trans(t0 + d) R0 Exp(r) (t0, R0 the registration)
#   6-11  tool: marker in the tip frame, position p (absolute, mm) and rotation Rt0 Exp(w)
#   12-19 joint offsets (torso mm, revolute deg)
#   20-67 "full": per joint dx dy dz (mm) droll dpitch dyaw (deg), in the URDF rpy convention
# Measurements: position in mm / s_p, orientation Log(R_meas^T R_pred) in rad / s_o.
#
# Procedure:
#  1. registration checks (README: 19.40 / 28.56 / 28.06 mm, positions only, nominal joints);
#  2. structural identifiability: weighted Jacobian at the registered nominal, base + tool
#     columns forced first, greedy column-pivoted QR (Businger-Golub) of the rest with a
#     relative tolerance 1e-8 on |R_kk| / max column norm, exact ties broken to the lowest
#     column index (offsets before origin errors);
#  3. nested candidates = prefixes of that pivot order (base + tool always in), scored by
#     K-fold CV (seeded permutation, numpy default_rng(seed).permutation, np.array_split);
#     rules: minimum CV and the smallest model within one SE of it; orderings: QR at
#     nominal, QR recomputed at the fitted full model, SVD truncation (top-k right singular
#     vectors of the base/tool-projected joint Jacobian);
#  4. held-out sessions re-registered (joint parameters kept, base 6 + tool point 3 refitted
#     on that session's positions) and transferred (training frames kept);
#  5. second case: trained on 07-01 (positions only), evaluated on 07-02 re-registered;
#  6. robust gross-error check on the full fit.
# Also: an automatic weighting (s_o / s_p from the full fit's per-axis residual RMS, iterated:
# 0.00517 rad/mm) and a MAP fit with a CV-chosen prior scale (the peer's map_cv analogue).
# Findings (2026-12 run): s_o = 0.001 rad reproduces the peer's figures (19.78 / 3.09,
# joint_offset 7.43 / 20.60 / 17.62, full 6.68 / 20.48 / 17.50); the only rule at or under both
# 08-05 -> July targets is the SVD path, CV minimum (= 1-SE), auto weighting: 7 directions,
# 20.34 / 17.27 mm, stable over K and seeds; no rule reaches 11.58 mm for 07-01 -> 07-02
# (best automatic 12.21-12.55, best prefix 12.08, peeking forward selection 11.89).
import os, sys, csv, math, time, xml.etree.ElementTree as ET
import numpy as np
from scipy.linalg import qr as scipy_qr
from scipy.optimize import least_squares
from scipy.stats import chi2, norm as normal
from multiprocessing import Pool

HERE = os.path.dirname(os.path.abspath(__file__))
DATA = os.path.join(HERE, "../../data/raw/tiago-pro")
JOINTS = ["torso_lift_joint"] + ["arm_right_%d_joint" % k for k in range(1, 8)]
TRAIN, VAL, CONF = "2026-08-05T1246", "2026-07-01T0913", "2026-07-02T0756"
D2R = np.pi / 180
TOL = 1e-8        # structural rank tolerance, relative to the largest column norm
TIE = 1e-6        # relative difference below which two pivot candidates are a tie
SP = 1.0          # mm
SO_GRID = [0.001, 0.003, 0.01, 0.03]   # rad; 0.001 reproduces the peer's training figures
TARGET = {"07-01": 20.40, "07-02": 17.28, "07-01->07-02": 11.58}


# ------------------------------------------------------------------ rotations
def rpy(r, p, y):
    """R = Rz(y) Ry(p) Rx(r), broadcast over arrays"""
    r, p, y = np.broadcast_arrays(np.asarray(r, float), np.asarray(p, float), np.asarray(y, float))
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    R = np.empty(r.shape + (3, 3))
    R[..., 0, 0] = cy * cp; R[..., 0, 1] = cy * sp * sr - sy * cr; R[..., 0, 2] = cy * sp * cr + sy * sr
    R[..., 1, 0] = sy * cp; R[..., 1, 1] = sy * sp * sr + cy * cr; R[..., 1, 2] = sy * sp * cr - cy * sr
    R[..., 2, 0] = -sp; R[..., 2, 1] = cp * sr; R[..., 2, 2] = cp * cr
    return R


def rpy1(r, p, y):
    """scalar version of rpy (speed)"""
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def expso3(w):
    th = np.linalg.norm(w, axis=-1)[..., None, None]
    K = np.zeros(w.shape[:-1] + (3, 3))
    K[..., 0, 1], K[..., 0, 2], K[..., 1, 2] = -w[..., 2], w[..., 1], -w[..., 0]
    K[..., 1, 0], K[..., 2, 0], K[..., 2, 1] = w[..., 2], -w[..., 1], w[..., 0]
    small = th < 1e-12
    ths = np.where(small, 1.0, th)
    A = np.where(small, 1.0, np.sin(ths) / ths)
    B = np.where(small, 0.5, (1 - np.cos(ths)) / ths ** 2)
    return np.eye(3) + A * K + B * (K @ K)


def logso3(R):
    c = np.clip((np.trace(R, axis1=-2, axis2=-1) - 1) / 2, -1, 1)
    th = np.arccos(c)
    v = np.stack([R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]], -1)
    small = th < 1e-9
    s = np.where(small, 1.0, th / np.where(small, 1.0, np.sin(th)))
    return 0.5 * s[..., None] * v


# ------------------------------------------------------------------ chain
def load_chain():
    root = ET.parse(os.path.join(DATA, "tiago_pro.urdf")).getroot()
    by_child = {j.find("child").get("link"): j for j in root.findall("joint")}
    link, chain = "gripper_right_pal_atc_base_link", []
    while link in by_child:
        j = by_child[link]; chain.append(j); link = j.find("parent").get("link")
    assert link == "base_footprint"
    F, out = np.eye(4), []
    for j in reversed(chain):
        o = j.find("origin")
        xyz = np.array([float(v) for v in o.get("xyz", "0 0 0").split()]) * 1000 if o is not None else np.zeros(3)
        r = np.array([float(v) for v in o.get("rpy", "0 0 0").split()]) if o is not None else np.zeros(3)
        T = np.eye(4); T[:3, :3] = rpy(*r); T[:3, 3] = xyz
        if j.get("type") == "fixed":
            F = F @ T
            continue
        # folding: the fixed joints before a moving one carry no rotation in this URDF, so the
        # folded origin keeps the moving joint's own rpy literally (re-extracting rpy from a
        # matrix would change the meaning of the rpy error parameters, e.g. arm_right_5 pitch 3.14)
        assert np.allclose(F[:3, :3], np.eye(3))
        ax = np.array([float(v) for v in j.find("axis").get("xyz").split()])
        assert ax[0] == 0 and ax[1] == 0 and abs(ax[2]) == 1, "every axis is +-z in this URDF"
        out.append(dict(name=j.get("name"), type=j.get("type"), xyz=F[:3, 3] + xyz, rpy=r, sign=ax[2]))
        F = np.eye(4)
    assert [c["name"] for c in out] == JOINTS
    return out, F


CHAIN, TAIL = load_chain()
NJ = len(CHAIN)
NP = 12 + NJ + 6 * NJ
NAMES = ["base_x", "base_y", "base_z", "base_rx", "base_ry", "base_rz",
         "tool_x", "tool_y", "tool_z", "tool_rx", "tool_ry", "tool_rz"]
SHORT = ["torso"] + ["j%d" % k for k in range(1, 8)]
NAMES += ["off_" + s for s in SHORT]
for s in SHORT:
    NAMES += [s + "." + e for e in ["dx", "dy", "dz", "droll", "dpitch", "dyaw"]]


def fk(X, ctx, Q):
    """X (B, NP) parameter sets, Q (N, 8) joints (torso mm, rad). Marker p (B,N,3) mm, R (B,N,3,3)."""
    B, N = X.shape[0], Q.shape[0]
    R = np.broadcast_to((ctx["R0"] @ expso3(X[:, 3:6] * D2R))[:, None], (B, N, 3, 3))
    p = np.broadcast_to((ctx["t0"] + X[:, 0:3])[:, None], (B, N, 3))
    for k, c in enumerate(CHAIN):
        e = X[:, 20 + 6 * k: 26 + 6 * k]
        a = c["rpy"] + e[:, 3:6] * D2R
        p = p + np.einsum("bnij,bj->bni", R, c["xyz"] + e[:, 0:3])
        R = R @ rpy(a[:, 0], a[:, 1], a[:, 2])[:, None]
        if c["type"] == "prismatic":
            p = p + R[..., :, 2] * (c["sign"] * (Q[None, :, k] + X[:, 12 + k][:, None]))[..., None]
        else:  # R <- R Rz(sign * theta), on the columns
            th = c["sign"] * (Q[None, :, k] + X[:, 12 + k][:, None] * D2R)
            ct, st = np.cos(th)[..., None], np.sin(th)[..., None]
            c0, c1 = R[..., :, 0], R[..., :, 1]
            R = np.stack([ct * c0 + st * c1, -st * c0 + ct * c1, R[..., :, 2]], -1)
    p = p + R @ TAIL[:3, 3]
    R = R @ TAIL[:3, :3]
    p = p + np.einsum("bnij,bj->bni", R, X[:, 6:9])
    R = R @ (ctx["Rt0"] @ expso3(X[:, 9:12] * D2R))[:, None]
    return p, R


# ------------------------------------------------------------------ data
def load(session):
    d = os.path.join(DATA, session)
    f = [x for x in sorted(os.listdir(d)) if x.endswith(".csv")][0]
    with open(os.path.join(d, f), newline="") as fh:
        r = csv.reader(fh); head = next(r); rows = [[float(v) for v in l] for l in r if l]
    A = np.array(rows); h = {n: i for i, n in enumerate(head)}
    Q = A[:, [h[n] for n in JOINTS]].copy(); Q[:, 0] *= 1000
    P = A[:, [h["x1"], h["y1"], h["z1"]]] * 1000
    Rm = rpy(A[:, h["phix1"]], A[:, h["phiy1"]], A[:, h["phiz1"]]) if "phix1" in h else None
    return dict(Q=Q, P=P, R=Rm, name=session)


def sub(S, idx):
    return dict(Q=S["Q"][idx], P=S["P"][idx], R=None if S["R"] is None else S["R"][idx], name=S["name"])


# ------------------------------------------------------------------ residuals and fits
def residuals(X, ctx, S, w):
    """w = (s_p, s_o or None). Weighted residuals (B, 6N) pose-major, or (B, 3N) positions only."""
    p, R = fk(X, ctx, S["Q"])
    rp = (p - S["P"]) / w[0]
    if w[1] is None:
        return rp.reshape(X.shape[0], -1)
    ro = logso3(np.swapaxes(S["R"], -1, -2) @ R) / w[1]
    return np.concatenate([rp, ro], -1).reshape(X.shape[0], -1)


def jr(phi, inverse=False):
    """right Jacobian of SO(3) (or its inverse) at rotation vectors phi (..., 3)"""
    th = np.linalg.norm(phi, axis=-1)[..., None, None]
    K = np.zeros(phi.shape[:-1] + (3, 3))
    K[..., 0, 1], K[..., 0, 2], K[..., 1, 2] = -phi[..., 2], phi[..., 1], -phi[..., 0]
    K[..., 1, 0], K[..., 2, 0], K[..., 2, 1] = phi[..., 2], -phi[..., 1], phi[..., 0]
    small = th < 1e-6
    t = np.where(small, 1.0, th)
    if inverse:
        c = np.where(small, 1 / 12, 1 / t ** 2 - (1 + np.cos(t)) / (2 * t * np.sin(t)))
        return np.eye(3) + 0.5 * K + c * (K @ K)
    a = np.where(small, 0.5, (1 - np.cos(t)) / t ** 2)
    b = np.where(small, 1 / 6, (t - np.sin(t)) / t ** 3)
    return np.eye(3) - a * K + b * (K @ K)


def jac(x, ctx, S, w, A=None):
    """analytic Jacobian of residuals() (N*6 or N*3, NP) @ A: every parameter is an elementary
    translation or rotation of part of the chain; orientation residuals through J_r^-1."""
    Q = S["Q"]; N = Q.shape[0]
    G = np.zeros((N, NP, 2, 3))  # per pose and parameter: world (v at the marker, omega)
    Rb = ctx["R0"] @ expso3(x[3:6] * D2R); pb = ctx["t0"] + x[0:3]
    R = np.broadcast_to(Rb, (N, 3, 3)); p = np.broadcast_to(pb, (N, 3))
    centres = []  # (param index, world axis (N,3), centre (N,3) or None for a translation)
    Jb = Rb @ jr(x[3:6] * D2R)
    for i in range(3):
        centres.append((i, np.broadcast_to(np.eye(3)[i], (N, 3)), None))
        centres.append((3 + i, np.broadcast_to(Jb[:, i] * D2R, (N, 3)), pb))
    for k, c in enumerate(CHAIN):
        e = x[20 + 6 * k: 26 + 6 * k]
        a = c["rpy"] + e[3:6] * D2R
        for i in range(3):
            centres.append((20 + 6 * k + i, R[:, :, i], None))
        p = p + R @ (c["xyz"] + e[0:3])
        centres.append((20 + 6 * k + 5, R[:, :, 2] * D2R, p))
        centres.append((20 + 6 * k + 4, (R @ np.array([-math.sin(a[2]), math.cos(a[2]), 0.0])) * D2R, p))
        R = R @ rpy1(a[0], a[1], a[2])
        centres.append((20 + 6 * k + 3, R[:, :, 0] * D2R, p))
        if c["type"] == "prismatic":
            centres.append((12 + k, c["sign"] * R[:, :, 2], None))
            p = p + R[:, :, 2] * (c["sign"] * (Q[:, k] + x[12 + k]))[:, None]
        else:
            centres.append((12 + k, c["sign"] * R[:, :, 2] * D2R, p))
            th = c["sign"] * (Q[:, k] + x[12 + k] * D2R)
            ct, st = np.cos(th)[:, None], np.sin(th)[:, None]
            c0, c1 = R[:, :, 0], R[:, :, 1]
            R = np.stack([ct * c0 + st * c1, -st * c0 + ct * c1, R[:, :, 2]], -1)
    p = p + R @ TAIL[:3, 3]; R = R @ TAIL[:3, :3]
    for i in range(3):
        centres.append((6 + i, R[:, :, i], None))
    p = p + R @ x[6:9]
    R = R @ (ctx["Rt0"] @ expso3(x[9:12] * D2R))
    Jt = jr(x[9:12] * D2R)
    for i in range(3):
        centres.append((9 + i, None, (R @ Jt[:, i]) * D2R))
    tr = [(j, ax) for j, ax, cen in centres if cen is None]
    ro = [(j, ax, cen) for j, ax, cen in centres if ax is not None and cen is not None]
    to = [(j, cen) for j, ax, cen in centres if ax is None]
    G[:, [j for j, _ in tr], 0] = np.stack([a for _, a in tr], 1)
    axs = np.stack([a for _, a, _ in ro], 1)
    cs = np.stack([np.broadcast_to(c, (N, 3)) for _, _, c in ro], 1)
    jr_ = [j for j, _, _ in ro]
    G[:, jr_, 1] = axs
    G[:, jr_, 0] = np.cross(axs, p[:, None] - cs)
    G[:, [j for j, _ in to], 1] = np.stack([c for _, c in to], 1)
    Jp = np.swapaxes(G[:, :, 0], 1, 2) / w[0]  # (N,3,NP)
    if w[1] is None:
        Jm = Jp.reshape(3 * N, NP)
    else:
        e = logso3(np.swapaxes(S["R"], -1, -2) @ R)
        Jo = jr(e, inverse=True) @ np.swapaxes(R, -1, -2) @ np.swapaxes(G[:, :, 1], 1, 2) / w[1]
        Jm = np.concatenate([Jp, Jo], 1).reshape(6 * N, NP)
    return Jm if A is None else Jm @ A


def jac_numeric(x, ctx, S, w, A=None, h=1e-5):
    """central differences along the columns of A (default: every parameter), mm / deg units"""
    A = np.eye(NP) if A is None else A
    X = np.concatenate([x + h * A.T, x - h * A.T])
    r = residuals(X, ctx, S, w)
    m = A.shape[1]
    return ((r[:m] - r[m:]) / (2 * h)).T


def fit(x0, A, ctx, S, w, z0=None, loss="linear", f_scale=1.0):
    """minimise over z, x = x0 + A z (A columns orthonormal)"""
    z0 = np.zeros(A.shape[1]) if z0 is None else z0
    f = lambda z: residuals((x0 + A @ z)[None], ctx, S, w)[0]
    J = lambda z: jac(x0 + A @ z, ctx, S, w, A)
    if loss == "linear":
        s = least_squares(f, z0, jac=J, method="lm", xtol=1e-10, ftol=1e-10, gtol=1e-10)
    else:
        s = least_squares(f, z0, jac=J, method="trf", loss=loss, f_scale=f_scale, xtol=1e-10, ftol=1e-10, gtol=1e-10)
    return x0 + A @ s.x


def kabsch(a, b):
    ac, bc = a.mean(0), b.mean(0)
    U, _, Vt = np.linalg.svd((a - ac).T @ (b - bc))
    D = np.diag([1, 1, np.sign(np.linalg.det(Vt.T @ U.T))])
    R = Vt.T @ D @ U.T
    return R, bc - R @ ac


def proj_so3(M):
    U, _, Vt = np.linalg.svd(M)
    return U @ np.diag([1, 1, np.linalg.det(U @ Vt)]) @ Vt


def bt_cols(ori):
    return list(range(9)) + ([9, 10, 11] if ori else [])


def register(S, xj, w, tool=None):
    """base 6 + tool point 3 (+ tool rotation 3 when w has s_o) with the joint parameters of xj kept.
    Kabsch start, LM, then the frames are re-centred (base and tool rotation deltas zero)."""
    x = np.zeros(NP); x[12:] = xj[12:]; x[6:9] = (0, 0, 137.0) if tool is None else tool
    ident = dict(R0=np.eye(3), t0=np.zeros(3), Rt0=np.eye(3))
    for _ in range(2 if tool is None else 1):
        p, R = fk(x[None], ident, S["Q"])
        Rb, tb = kabsch(p[0], S["P"])
        ctx = dict(R0=Rb, t0=tb, Rt0=np.eye(3)); x[0:6] = 0; x[9:12] = 0
        if w[1] is not None:
            ctx["Rt0"] = proj_so3(np.einsum("nji,njk->ik", Rb @ R[0], S["R"]))
        x = fit(x, np.eye(NP)[:, bt_cols(w[1] is not None)], ctx, S, w)
    ctx = dict(R0=ctx["R0"] @ expso3(x[3:6] * D2R), t0=ctx["t0"] + x[0:3], Rt0=ctx["Rt0"] @ expso3(x[9:12] * D2R))
    x[0:6] = 0; x[9:12] = 0
    return x, ctx


def pos_err(x, ctx, S):
    p, _ = fk(x[None], ctx, S["Q"])
    return np.linalg.norm(p[0] - S["P"], axis=1)


def rms(v):
    return float(np.sqrt(np.mean(np.square(v))))


def ori_rms_deg(x, ctx, S):
    _, R = fk(x[None], ctx, S["Q"])
    return rms(np.linalg.norm(logso3(np.swapaxes(S["R"], -1, -2) @ R[0]), axis=1)) / D2R


def rereg(xf, S):
    """held-out session re-registered: joint parameters of xf kept, base 6 + tool point 3 refitted"""
    x, c = register(S, xf, (SP, None), tool=xf[6:9])
    return rms(pos_err(x, c, S))


# ------------------------------------------------------------------ structural order
def pivoted_qr(J, cols, tol_abs, forced_basis=None):
    """greedy column-pivoted QR (Businger-Golub) of J[:, cols] after projecting off forced_basis.
    Ties (relative difference < TIE) go to the lowest column index. Returns (order, |R_kk|)."""
    Q = np.zeros((J.shape[0], 0)) if forced_basis is None else forced_basis
    W = J[:, cols].copy()
    for _ in range(2):
        W -= Q @ (Q.T @ W)
    left, order, diag = list(range(len(cols))), [], []
    while left:
        n = np.linalg.norm(W[:, left], axis=0)
        best = n.max()
        if best <= tol_abs:
            break
        i = left[int(np.argmax(n >= best * (1 - TIE)))]  # lowest index among the ties
        q = W[:, i] / np.linalg.norm(W[:, i])
        order.append(cols[i]); diag.append(float(np.linalg.norm(W[:, i])))
        left.remove(i)
        for _ in range(2):
            W[:, left] -= np.outer(q, q @ W[:, left])
        Q = np.hstack([Q, q[:, None]])
    return order, np.array(diag), Q


def structural(J, ori):
    """base + tool block first, then the joint columns. Returns (bt kept, joint order, info)."""
    scale = np.max(np.linalg.norm(J, axis=0))
    bt, dbt, Qb = pivoted_qr(J, bt_cols(ori), TOL * scale)
    order, dj, _ = pivoted_qr(J, list(range(12, NP)), TOL * scale, Qb)
    # largest dropped pivot (how close the rank decision was) and a scipy cross-check of the rank
    _, rest, _ = pivoted_qr(J, [c for c in range(12, NP) if c not in order], 0.0, np.hstack([Qb, _basis(J, order, Qb)]))
    R = scipy_qr(J[:, sorted(bt) + list(range(12, NP))], mode="r", pivoting=True)[0]
    rank_scipy = int(np.sum(np.abs(np.diag(R)) > TOL * np.abs(R[0, 0])))
    info = dict(last_kept=dj[-1] / scale, first_dropped=(rest[0] / scale if len(rest) else 0.0),
                rank_scipy=rank_scipy, n_bt=len(bt))
    return sorted(bt), order, info


def _basis(J, cols, Qb):
    W = J[:, cols] - Qb @ (Qb.T @ J[:, cols])
    return np.linalg.qr(W)[0] if cols else np.zeros((J.shape[0], 0))


def svd_path(J, bt, ori):
    """right singular vectors of the joint columns projected off the base/tool block"""
    scale = np.max(np.linalg.norm(J, axis=0))
    Qb = np.linalg.qr(J[:, bt])[0]
    jc = list(range(12, NP))
    Jp = J[:, jc] - Qb @ (Qb.T @ J[:, jc])
    _, s, Vt = np.linalg.svd(Jp, full_matrices=False)
    k = int(np.sum(s > TOL * scale))
    V = np.zeros((NP, k)); V[12:, :] = Vt[:k].T
    return V


# ------------------------------------------------------------------ cross-validation
def folds(n, K, seed):
    return np.array_split(np.random.default_rng(seed).permutation(n), K)


def cv_path(S, ctx, x0, bt, Ajs, K, seed, w):
    """nested models Ajs (joint maps). Returns per model x fold: position SSE, weighted SSE, counts."""
    n = len(S["Q"]); E = np.eye(NP)[:, bt]
    M = len(Ajs); sse = np.zeros((M, K)); wsse = np.zeros((M, K)); cnt = np.zeros(K)
    for k, te in enumerate(folds(n, K, seed)):
        tr = np.setdiff1d(np.arange(n), te)
        Str, Ste = sub(S, tr), sub(S, te)
        cnt[k] = len(te); xp = x0.copy()
        for m, Aj in enumerate(Ajs):
            A = np.hstack([E, Aj])
            xp = fit(x0, A, ctx, Str, w, A.T @ (xp - x0))  # warm start from the previous model
            sse[m, k] = np.sum(pos_err(xp, ctx, Ste) ** 2)
            wsse[m, k] = np.sum(residuals(xp[None], ctx, Ste, w) ** 2)
    return dict(sse=sse, wsse=wsse, cnt=cnt)


def cv_scores(r, key):
    """pooled RMS over all held-out poses (score), fold-RMS mean and its standard error"""
    pooled = np.sqrt(r[key].sum(1) / r["cnt"].sum())
    fr = np.sqrt(r[key] / r["cnt"])
    return pooled, fr.mean(1), fr.std(1, ddof=1) / np.sqrt(fr.shape[1])


def choose(score, se):
    """(index of the minimum, smallest index within one SE of the minimum)"""
    i = int(np.argmin(score))
    return i, int(np.argmax(score <= score[i] + se[i]))


# ------------------------------------------------------------------ one study
SESS = {}


def session(name):
    if name not in SESS:
        SESS[name] = load(name)
    return SESS[name]


def setup(train, so):
    S = session(train)
    ori = S["R"] is not None and so is not None
    w = (SP, so if ori else None)
    x, ctx = register(S, np.zeros(NP), w)
    J = jac(x, ctx, S, w)
    bt, order, info = structural(J, ori)
    return S, w, x, ctx, J, bt, order, info


def path_maps(kind, S, w, x, ctx, J, bt, order):
    I = np.eye(NP)
    if kind == "qr_nominal":
        return [I[:, order[:m]] for m in range(len(order) + 1)], order
    if kind == "qr_fitted":
        xf = fit(x, I[:, bt + order], ctx, S, w)
        _, order2, _ = structural(jac(xf, ctx, S, w), w[1] is not None)
        return [I[:, order2[:m]] for m in range(len(order2) + 1)], order2
    if kind == "svd":
        V = svd_path(J, bt, w[1] is not None)
        return [V[:, :m] for m in range(V.shape[1] + 1)], None
    raise ValueError(kind)


def job(args):
    """one CV path; with evaluate, also every prefix fitted on the whole training session and
    scored on the held-out sessions"""
    train, so, kind, K, seed, evaluate = args
    t = time.time()
    S, w, x, ctx, J, bt, order, info = setup(train, so)
    Ajs, ordr = path_maps(kind, S, w, x, ctx, J, bt, order)
    r = cv_path(S, ctx, x, bt, Ajs, K, seed, w)
    out = dict(args=args, r=r, order=ordr, n_bt=len(bt), info=info, rows=None)
    if evaluate:
        rows = []; xp = x.copy()
        for Aj in Ajs:
            A = np.hstack([np.eye(NP)[:, bt], Aj])
            xp = fit(x, A, ctx, S, w, A.T @ (xp - x))
            row = dict(train_mm=rms(pos_err(xp, ctx, S)), train_deg=ori_rms_deg(xp, ctx, S) if w[1] else np.nan)
            for lab, nm in (("07-01", VAL), ("07-02", CONF)):
                if nm == train:
                    continue
                V = session(nm)
                row[lab] = rereg(xp, V)
                row[lab + " tr"] = rms(pos_err(xp, ctx, V))
            rows.append(row)
        out["rows"] = rows
    out["sec"] = time.time() - t
    return out


def fixed_model(train, so, cols):
    """a named model (registration, joint_offset, full) fitted on the training session"""
    S, w, x, ctx, J, bt, order, info = setup(train, so)
    A = np.eye(NP)[:, bt + cols(J, bt, order, w)]
    xf = fit(x, A, ctx, S, w)
    return xf, ctx, S, w, A.shape[1]


def offsets_identifiable(J, bt, order, w):
    scale = np.max(np.linalg.norm(J, axis=0))
    Qb = np.linalg.qr(J[:, bt])[0]
    o, _, _ = pivoted_qr(J, list(range(12, 20)), TOL * scale, Qb)
    return sorted(o)


# ------------------------------------------------------------------ robust check
def robust_check(train, so):
    """full model (all identifiable) fitted by least squares and by a soft-l1 robust fit; poses
    whose internally studentised residual, scaled by a robust (median-based) scale instead of
    the a-priori sigma, passes the 0.999 chi-square quantile (3 dof) are counted, for position
    and for orientation separately; also per component at the two-sided 0.999 normal quantile."""
    S, w, x, ctx, J, bt, order, info = setup(train, so)
    A = np.eye(NP)[:, bt + order]
    out = {}
    for how in ("ls", "soft_l1"):
        xf = fit(x, A, ctx, S, w) if how == "ls" else fit(x, A, ctx, S, w, loss="soft_l1", f_scale=3.0)
        r = residuals(xf[None], ctx, S, w)[0]
        Jf = jac(xf, ctx, S, w, A)
        U = np.linalg.svd(Jf, full_matrices=False)[0]
        h = np.sum(U ** 2, 1)                    # leverage per residual component
        d = 6 if w[1] else 3
        n = len(S["Q"]); r = r.reshape(n, d); h = h.reshape(n, d)
        m = n * d; p = A.shape[1]
        res = {}
        for blk, sl, unit in (("pos", slice(0, 3), w[0]), ("ori", slice(3, 6), w[1])):
            if sl.start >= d:
                continue
            e = r[:, sl] * unit                   # mm or rad
            t = e / np.sqrt(1 - h[:, sl])         # studentised components
            nrm = np.linalg.norm(e, axis=1)
            s_norm = np.median(nrm) / np.sqrt(chi2.ppf(0.5, 3)) * np.sqrt(m / (m - p))
            s_mad = 1.4826 * np.median(np.abs(e - np.median(e, 0))) * np.sqrt(m / (m - p))
            for lab, s in (("median-norm", s_norm), ("MAD", s_mad), ("a-priori", unit)):
                stat = np.sum(t ** 2, 1) / s ** 2
                flag = np.where(stat > chi2.ppf(0.999, 3))[0]
                comp = int(np.sum(np.abs(t) / s > normal.ppf(1 - 0.0005)))
                bonf = np.where(stat > chi2.ppf(1 - 0.001 / n, 3))[0]
                res[(blk, lab)] = dict(scale=s, flagged=list(flag), comp=comp, bonf=list(bonf),
                                       worst=int(np.argmax(stat)), worst_val=float(nrm[int(np.argmax(stat))]))
        out[how] = res
    return out


# ------------------------------------------------------------------ MAP with a CV-chosen prior scale
# The peer's "map_cv" analogue (not a subset rule): every origin error (48) free, a Gaussian
# prior N(0, (c * sd)^2) on each (sd: 1 mm, 2 mrad; core's defaults), c chosen by the same K-fold CV.
MAP_GRID = [0.1, 0.2, 0.3, 0.5, 1.0, 2.0, 5.0]
PRIOR_SD = np.array([1.0] * 3 + [2e-3 / D2R] * 3)


def fit_map(x0, ctx, S, w, c, z0=None):
    ori = w[1] is not None
    cols = bt_cols(ori) + list(range(20, NP)); A = np.eye(NP)[:, cols]; nb = len(bt_cols(ori))
    sd = np.tile(PRIOR_SD, NJ) * c
    f = lambda z: np.concatenate([residuals((x0 + A @ z)[None], ctx, S, w)[0], z[nb:] / sd])
    Jp = np.zeros((len(sd), len(cols))); Jp[:, nb:] = np.diag(1 / sd)
    J = lambda z: np.vstack([jac(x0 + A @ z, ctx, S, w, A), Jp])
    s = least_squares(f, np.zeros(len(cols)) if z0 is None else z0, jac=J, method="lm", xtol=1e-10, ftol=1e-10, gtol=1e-10)
    return x0 + A @ s.x


def map_job(args):
    train, so, K, seed = args
    S = session(train); ori = S["R"] is not None and so is not None; w = (SP, so if ori else None)
    x, ctx = register(S, np.zeros(NP), w)
    n = len(S["Q"]); F = folds(n, K, seed)
    sse = np.zeros((len(MAP_GRID), K)); cnt = np.array([len(te) for te in F], float)
    for k, te in enumerate(F):
        tr = np.setdiff1d(np.arange(n), te)
        for g, c in enumerate(MAP_GRID):
            sse[g, k] = np.sum(pos_err(fit_map(x, ctx, sub(S, tr), w, c), ctx, sub(S, te)) ** 2)
    r = dict(sse=sse, wsse=sse, cnt=cnt)
    sc, _, se = cv_scores(r, "sse")
    i, j = choose(sc, se)  # 1-SE here: the smallest c (tightest prior) within one SE
    out = dict(args=args, sc=sc, se=se, rows={})
    for lab, g in (("min", i), ("1se", j)):
        xf = fit_map(x, ctx, S, w, MAP_GRID[g])
        row = dict(c=MAP_GRID[g], cv=sc[g], train_mm=rms(pos_err(xf, ctx, S)), train_deg=ori_rms_deg(xf, ctx, S) if w[1] else np.nan)
        for l2, nm in (("07-01", VAL), ("07-02", CONF)):
            if nm != train:
                row[l2] = rereg(xf, session(nm)); row[l2 + " tr"] = rms(pos_err(xf, ctx, session(nm)))
        out["rows"][lab] = row
    return out


def auto_so(iters=20):
    """variance-component weighting: s_o / s_p = per-axis RMS of the orientation (rad) and
    position (mm) residuals of the full (all identifiable) fit, iterated from 0.01 to a fixed
    point (relative change < 1e-4; 0.005167 here), returned to 3 significant digits"""
    so = 0.01
    for _ in range(iters):
        S, w, x, ctx, J, bt, order, info = setup(TRAIN, so)
        xf = fit(x, np.eye(NP)[:, bt + order], ctx, S, w)
        r = residuals(xf[None], ctx, S, (1.0, 1.0))[0].reshape(-1, 6)
        new = SP * np.sqrt(np.mean(r[:, 3:] ** 2)) / np.sqrt(np.mean(r[:, :3] ** 2))
        done = abs(new - so) < 1e-4 * so
        so = new
        if done:
            break
    return float("%.3g" % so)


def cv_fixed(train, so, cols_fn, K=5, seed=0):
    S, w, x, ctx, J, bt, order, info = setup(train, so)
    A = np.eye(NP)[:, bt + cols_fn(J, bt, order, w)]
    r = cv_path(S, ctx, x, bt, [A[:, len(bt):]], K, seed, w)
    return cv_scores(r, "sse")[0][0]


def oracle(steps=14):
    """--oracle: how low can 07-01 -> 07-02 go at all? Forward selection over the 56 joint
    columns trained on 07-01, scored on 07-02 re-registered itself (not a rule: it peeks)."""
    S, C, w = session(VAL), session(CONF), (SP, None)
    x, ctx = register(S, np.zeros(NP), w)
    bt = bt_cols(False); I = np.eye(NP); J = jac(x, ctx, S, w); sel = []
    print("\noracle forward selection, 07-01 -> 07-02 re-registered (peeks at 07-02; a bound, not a rule)")
    for step in range(steps):
        best = None
        for c in range(12, NP):
            if c in sel or np.linalg.matrix_rank(J[:, bt + sel + [c]], tol=TOL * np.abs(J).max()) < len(bt + sel) + 1:
                continue
            xf = fit(x, I[:, bt + sel + [c]], ctx, S, w)
            v = rereg(xf, C)
            if best is None or v < best[0]:
                best = (v, c, rms(pos_err(xf, ctx, S)))
        sel.append(best[1])
        print("   %2d  + %-10s 07-02 %.2f mm (07-01 training %.2f)" % (step + 1, NAMES[best[1]], best[0], best[2]))


# ------------------------------------------------------------------ main
def fmt_idx(v):
    return "[" + " ".join(str(int(i)) for i in v) + "]"


def main():
    quick = "--quick" in sys.argv
    t0 = time.time()
    so_auto = auto_so()
    grid = sorted(set([0.001, 0.003, so_auto, 0.01, 0.03]))
    # CV paths, run in 2 worker processes while this one does the serial parts
    jobs = [(TRAIN, so, "qr_nominal", 5, 0, True) for so in grid] + [(VAL, None, "qr_nominal", 5, 0, True)]
    KS = [(5, 1), (5, 2), (10, 0)]
    SENS = ((TRAIN, 0.001, "qr_nominal"), (TRAIN, so_auto, "qr_nominal"), (TRAIN, so_auto, "svd"),
            (VAL, None, "qr_nominal"), (VAL, None, "svd"))
    sens, maps = [], []
    if not quick:
        jobs += [(TRAIN, so, "svd", 5, 0, True) for so in grid]
        jobs += [(TRAIN, so_auto, "qr_fitted", 5, 0, True), (VAL, None, "svd", 5, 0, True)]
        sens = [(tr, so, k, K, seed, False) for K, seed in KS[::-1] for tr, so, k in SENS]  # K=10 first
        maps = [(TRAIN, 0.001, 5, 0), (TRAIN, so_auto, 5, 0), (VAL, None, 5, 0)]
    pool = Pool(2)
    ra = pool.map_async(job, jobs + sens, chunksize=1)
    rm = pool.map_async(map_job, maps, chunksize=1)

    print("TIAGo Pro right arm: automatic model selection, independent reference (numpy/scipy)")
    print("targets (peer): 08-05-trained, re-registered 07-01 <= %.2f mm, 07-02 <= %.2f mm; 07-01-trained -> 07-02 <= %.2f mm\n"
          % (TARGET["07-01"], TARGET["07-02"], TARGET["07-01->07-02"]))
    print("1. registration checks (base 6 + tool point 3, positions only, nominal joints)")
    ref = {TRAIN: 19.40, VAL: 28.56, CONF: 28.06}
    for s in (TRAIN, VAL, CONF):
        S = session(s); x, c = register(S, np.zeros(NP), (SP, None))
        print("   %s  %2d poses  RMS %6.2f mm (README %5.2f)  tool point (%.2f, %.2f, %.2f) mm" % (
            s, len(S["Q"]), rms(pos_err(x, c, S)), ref[s], *x[6:9]))
    S = session(TRAIN)
    print("   08-05 with orientation (base 6 + tool 6), s_p = 1 mm; peer 19.78 mm / 3.09 deg:")
    for so in grid:
        x, c = register(S, np.zeros(NP), (SP, so))
        print("     s_o = %-7g rad%s: %6.2f mm / %4.2f deg" % (so, " (auto)" if so == so_auto else "",
                                                             rms(pos_err(x, c, S)), ori_rms_deg(x, c, S)))
    print("   auto weighting (variance components of the full fit, iterated): s_o / s_p = %g rad/mm" % so_auto)

    print("\n2. structural identifiability (weighted Jacobian at the registered nominal, tol %.0e, ties to the lowest column)" % TOL)
    for train, so in ((TRAIN, 0.001), (TRAIN, so_auto), (VAL, None)):
        _, w, _, _, _, bt, order, info = setup(train, so)
        print("   %s s_o=%s: base/tool %d + joint %d = %d (scipy pivoted-QR rank %d); |R_kk|/max: last kept %.2e, first dropped %.1e" % (
            train, so, len(bt), len(order), len(bt) + len(order), info["rank_scipy"], info["last_kept"], info["first_dropped"]))
        print("     order: " + " ".join(NAMES[i] for i in order))
        S_, w_, x_, ctx_, J_ = setup(train, so)[:5]
        Jn = jac_numeric(x_, ctx_, S_, w_)
        V = svd_path(J_, bt, w_[1] is not None)
        Qb = np.linalg.qr(J_[:, bt])[0]; Jp = J_[:, 12:] - Qb @ (Qb.T @ J_[:, 12:])
        sv = np.linalg.svd(Jp, compute_uv=False); sv = sv / sv[0]
        print("     analytic vs numeric Jacobian: max |diff| / max |J| = %.1e" % (np.abs(J_ - Jn).max() / np.abs(Jn).max()))
        print("     SVD path, singular values / first: " + " ".join("%.3f" % v for v in sv[:len(order)]) + "  | next %.1e" % sv[len(order)])
        print("     first 8 SVD directions, largest loadings: " + "; ".join(
            "%d: " % (d + 1) + " ".join("%s%+.2f" % (NAMES[i], V[i, d]) for i in np.argsort(-np.abs(V[:, d]))[:3]) for d in range(8)))
    sys.stdout.flush()

    # fixed ladder and robust check, while the workers run
    ladder = {}
    fixed = (("registration only", lambda J, bt, o, w: []), ("joint_offset", offsets_identifiable),
             ("full (all identifiable)", lambda J, bt, o, w: o))
    for lab, cols in fixed:
        xv, _, _, _, nv = fixed_model(VAL, None, cols)
        ladder[(VAL, lab)] = (nv, cv_fixed(VAL, None, cols), rereg(xv, session(CONF)))
        for so in grid:
            xf, ctx, S, w, npar = fixed_model(TRAIN, so, cols)
            ladder[(so, lab)] = (npar, rms(pos_err(xf, ctx, S)), ori_rms_deg(xf, ctx, S), cv_fixed(TRAIN, so, cols),
                                 rereg(xf, session(VAL)), rms(pos_err(xf, ctx, session(VAL))),
                                 rereg(xf, session(CONF)), rms(pos_err(xf, ctx, session(CONF))))
    robust = [((tr, so), robust_check(tr, so)) for tr, so in ((TRAIN, 0.001), (TRAIN, so_auto), (VAL, None), (CONF, None))]
    res, mres = ra.get(), rm.get()
    pool.close(); pool.join()
    R = {r["args"]: r for r in res}
    M = {r["args"][:2]: r for r in mres}

    def picks(r, key):
        sc, fm, se = cv_scores(r["r"], key)
        return choose(sc, se), sc

    vk = [k for k in ("qr_nominal", "qr_fitted", "svd") if (VAL, None, k, 5, 0, True) in R]
    crossday = {}
    for k in vk:
        r = R[(VAL, None, k, 5, 0, True)]
        (imin, i1se), sc = picks(r, "sse")
        crossday[k] = dict(r=r, min=imin, se1=i1se, sc=sc)

    print("\n3-5. models and rules. CV = K-fold (K=5, seed 0) pooled held-out position RMS within the training session;")
    print("     07-01 / 07-02 = re-registered held-out RMS (transfer in brackets); right block: the same rule trained on 07-01")
    print("     (positions only) -> 07-02 re-registered. mm; train deg.  [1] 07-01 target met, [2] 07-02, [3] 07-01->07-02")
    print("     'pos' / 'wchi': CV metric position RMS / weighted chi (position and orientation); min / 1se: the rule")
    hdr = "   %-24s %4s %13s %6s %6s %8s %6s %8s | %4s %6s %6s" % (
        "rule", "npar", "train mm/deg", "CV", "07-01", "(tr)", "07-02", "(tr)", "npar", "CV", "01->02")
    flags = lambda a, b, c: "".join(t for t, ok in (("[1]", a <= TARGET["07-01"]), ("[2]", b <= TARGET["07-02"]),
                                                      ("[3]", c <= TARGET["07-01->07-02"])) if ok)
    line = "   %-24s %4d %6.2f / %4.2f %6.2f %6.2f %8s %6.2f %8s | %4d %6.2f %6.2f  %s"
    for so in grid:
        print("\n   s_p = 1 mm, s_o = %g rad%s" % (so, " (auto)" if so == so_auto else ""))
        print(hdr)
        for lab, _ in fixed:
            npar, tm, td, cv, a, atr, b, btr = ladder[(so, lab)]
            nv, cvv, c = ladder[(VAL, lab)]
            print(line % (lab, npar, tm, td, cv, a, "(%.2f)" % atr, b, "(%.2f)" % btr, nv, cvv, c, flags(a, b, c)))
        for k in ("qr_nominal", "qr_fitted", "svd"):
            if (TRAIN, so, k, 5, 0, True) not in R:
                continue
            r = R[(TRAIN, so, k, 5, 0, True)]
            psc = cv_scores(r["r"], "sse")[0]
            cd = crossday.get(k) or crossday["qr_nominal"]
            for key, klab in (("sse", "pos"), ("wsse", "wchi")):
                (imin, i1se), _ = picks(r, key)
                for rule, i in (("min", imin), ("1se", i1se)):
                    j = cd["min"] if rule == "min" else cd["se1"]
                    row = r["rows"][i]; rowv = cd["r"]["rows"][j]
                    print(line % ("%s %s %s" % (k, klab, rule), r["n_bt"] + i, row["train_mm"], row["train_deg"], psc[i],
                                  row["07-01"], "(%.2f)" % row["07-01 tr"], row["07-02"], "(%.2f)" % row["07-02 tr"],
                                  cd["r"]["n_bt"] + j, cd["sc"][j], rowv["07-02"], flags(row["07-01"], row["07-02"], rowv["07-02"])))
        if (TRAIN, so) in M:
            mv = M[(VAL, None)]
            for rule in ("min", "1se"):
                row = M[(TRAIN, so)]["rows"][rule]; rv = mv["rows"][rule]
                print(line % ("MAP c=%g (cv %s)" % (row["c"], rule), 60, row["train_mm"], row["train_deg"], row["cv"], row["07-01"],
                              "(%.2f)" % row["07-01 tr"], row["07-02"], "(%.2f)" % row["07-02 tr"], 57, rv["cv"], rv["07-02"],
                              flags(row["07-01"], row["07-02"], rv["07-02"]) + "  (07-01: c=%g)" % rv["c"]))

    print("\n   every prefix: m joint params: CV / 07-01 / 07-02 re-registered   (* = targets 1 and 2 met)")
    for (tr, so, k, K, seed, ev), r in sorted(R.items(), key=lambda kv: (kv[0][0] != TRAIN, kv[0][2], kv[0][1] or 0)):
        if not ev or tr != TRAIN:
            continue
        sc = cv_scores(r["r"], "sse")[0]
        cells = ["%2d: %5.2f %5.2f %5.2f%s" % (m, sc[m], rw["07-01"], rw["07-02"],
                 "*" if rw["07-01"] <= TARGET["07-01"] and rw["07-02"] <= TARGET["07-02"] else " ") for m, rw in enumerate(r["rows"])]
        print("   %s, s_o=%g:" % (k, so))
        for i in range(0, len(cells), 5):
            print("     " + "   ".join(cells[i:i + 5]))
    for k in vk:
        cd = crossday[k]
        cells = ["%2d: %5.2f %5.2f%s" % (m, cd["sc"][m], rw["07-02"], "*" if rw["07-02"] <= TARGET["07-01->07-02"] else " ")
                 for m, rw in enumerate(cd["r"]["rows"])]
        print("   trained on 07-01, %s: m: CV / 07-02 re-registered   (* = target 3 met)" % k)
        for i in range(0, len(cells), 5):
            print("     " + "   ".join(cells[i:i + 5]))
    best = min(rw["07-02"] for k in vk for rw in crossday[k]["r"]["rows"])
    print("   best 07-01->07-02 over every prefix of every ordering: %.2f mm (target %.2f)" % (best, TARGET["07-01->07-02"]))

    if sens:
        print("\n   sensitivity of the choice to K and the fold seed: m (joint params) and its held-out RMS")
        for train, so, k in SENS:
            base = R[(train, so, k, 5, 0, True)]
            f = (lambda i: "%.2f/%.2f" % (base["rows"][i]["07-01"], base["rows"][i]["07-02"])) if train == TRAIN else (lambda i: "%.2f" % base["rows"][i]["07-02"])
            print("   trained on %s, s_o=%s, %s:" % (train, so, k))
            for K, seed in [(5, 0)] + KS:
                r = base if (K, seed) == (5, 0) else R[(train, so, k, K, seed, False)]
                (imin, i1se), _ = picks(r, "sse")
                print("     K=%-2d seed %d: min m=%2d (%s)   1se m=%2d (%s)" % (K, seed, imin, f(imin), i1se, f(i1se)))
        print("   MAP-CV grid c = %s; CV scores:" % MAP_GRID)
        for key, r in M.items():
            print("     %s s_o=%s: %s" % (key[0], key[1], " ".join("%.2f" % v for v in r["sc"])))

    print("\n6. gross-error check on the full fit: pose statistic t'(I-H_ii)^-1 t / s^2 with a robust scale s, flagged above")
    print("   chi2(3) 0.999 (and 0.999 Bonferroni over the poses), position and orientation separately; 'a-priori' uses s_p / s_o")
    for (train, so), out in robust:
        for how, res_ in out.items():
            for (blk, lab), v in res_.items():
                unit = "mm " if blk == "pos" else "deg"
                sc = v["scale"] if blk == "pos" else v["scale"] / D2R
                print("   %s s_o=%-6s %-7s %s %-11s s=%6.3f %s: %2d flagged %s, Bonferroni %s; worst pose %d (%.2f %s)" % (
                    train, so, how, blk, lab, sc, unit, len(v["flagged"]), fmt_idx(v["flagged"]) if len(v["flagged"]) < 8 else "",
                    fmt_idx(v["bonf"]) if len(v["bonf"]) < 8 else "%d poses" % len(v["bonf"]),
                    v["worst"], v["worst_val"] if blk == "pos" else v["worst_val"] / D2R, unit))
    print("\n%d CV paths + %d MAP paths, %.0f s wall" % (len(jobs) + len(sens), len(maps), time.time() - t0))
    if "--oracle" in sys.argv:
        oracle()


if __name__ == "__main__":
    main()

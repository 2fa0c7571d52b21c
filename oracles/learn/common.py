"""Shared pieces of the learning-core oracles: gaze-like data and the numpy FALKON reference."""
import numpy as np

# 19 face keypoints of the mutual-gaze feature (hsp-iit/mutual-gaze-classifier-demo): BODY_25 [0, 15, 16, 17, 18]
# (nose, eyes, ears) + face-70 [36..47, 68, 69] (eye contours, pupils). A 3-D head template in
# metres, x right, y down, z towards the camera.
def _template():
    pts = [(0.0, 0.02, 0.10),                       # nose
           (-0.032, -0.01, 0.075), (0.032, -0.01, 0.075),   # eyes
           (-0.075, 0.0, 0.0), (0.075, 0.0, 0.0)]           # ears
    for cx in (-0.032, 0.032):                     # eye contours, 6 each
        for k in range(6):
            a = 2 * np.pi * k / 6
            pts.append((cx + 0.012 * np.cos(a), -0.01 + 0.005 * np.sin(a), 0.075))
    pts += [(-0.032, -0.01, 0.078), (0.032, -0.01, 0.078)]  # pupils
    return np.array(pts)


TEMPLATE = _template()


def rot(yaw, pitch):
    cy, sy, cp, sp = np.cos(yaw), np.sin(yaw), np.cos(pitch), np.sin(pitch)
    ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    rx = np.array([[1, 0, 0], [0, cp, -sp], [0, sp, cp]])
    return rx @ ry


def gaze_like(n, rng):
    """n samples of (57-D stored feature, 38-D classifier input, eye-contact label, participant)."""
    feats57, feats38, labels, groups = [], [], [], []
    for i in range(n):
        # Half the frames look near the robot; people turn the head more than the eyes.
        if rng.random() < 0.5:
            hy, hp = rng.normal(0, 0.12), rng.normal(0, 0.08)
        else:
            hy, hp = rng.uniform(-0.9, 0.9), rng.uniform(-0.45, 0.45)
        ey, ep = rng.normal(0, 0.04), rng.normal(0, 0.03)  # eye-in-head rotation
        contact = abs(hy + ey) < 0.2 and abs(hp + ep) < 0.15
        pts = TEMPLATE @ rot(hy, hp).T
        # Pupils move with the eyes.
        pts[17, 0] += 0.006 * np.sin(ey + hy)
        pts[18, 0] += 0.006 * np.sin(ey + hy)
        pts[17, 1] += 0.004 * np.sin(ep + hp)
        pts[18, 1] += 0.004 * np.sin(ep + hp)
        z = 1.2 + rng.uniform(-0.4, 0.8)
        uv = 617.0 * pts[:, :2] / (z - pts[:, 2:3]) + np.array([320.0, 200.0])
        uv += rng.normal(0, 0.4, uv.shape)
        conf = rng.uniform(0.6, 0.95, 19)
        # Ears turn out of view, and OpenPose sometimes misses a joint.
        if hy > 0.5:
            conf[3] = 0.0
        if hy < -0.5:
            conf[4] = 0.0
        conf[rng.random(19) < 0.03] = 0.0
        uv[conf == 0] = 0.0
        valid = (conf > 0.1) & ~np.all(uv == 0, axis=1)
        cen = uv[valid].mean(axis=0)
        off = uv - cen
        off[~valid] = 0.0
        scale = np.max(np.linalg.norm(off[valid], axis=1))
        off = off / scale
        feats57.append(np.concatenate([off.ravel(), conf]))
        feats38.append((off * conf[:, None]).ravel())
        labels.append(int(contact))
        groups.append(i % 24)
    return np.array(feats57), np.array(feats38), np.array(labels), np.array(groups)


def gaussian(a, b, sigma):
    d2 = (a * a).sum(1)[:, None] + (b * b).sum(1)[None, :] - 2 * a @ b.T
    return np.exp(-np.maximum(d2, 0) / (2 * sigma * sigma))


def falkon(x, y, centres, sigma, lam, maxiter=20, tol=1e-7, jitter=1e-13, block=None):
    """FALKON (Rudi et al. 2017, Alg. 1) in numpy; K_nM recomputed in blocks each iteration as
    the paper's MATLAB code does unless block is None (then it is kept)."""
    n, m = x.shape[0], centres.shape[0]
    if y.ndim == 1:
        y = y[:, None]
    kmm = gaussian(centres, centres, sigma) + jitter * m * np.eye(m)
    T = np.linalg.cholesky(kmm).T            # upper, T'T = K_MM + jitter
    A = np.linalg.cholesky(T @ T.T / m + lam * np.eye(m)).T
    from scipy.linalg import solve_triangular as st
    knm_full = gaussian(x, centres, sigma) if block is None else None

    def knm_t_knm(u, v):
        if knm_full is not None:
            return knm_full.T @ (knm_full @ u + v)
        w = np.zeros((m, u.shape[1]))
        for s in range(0, n, block):
            kr = gaussian(x[s:s + block], centres, sigma)
            w += kr.T @ (kr @ u + v[s:s + block])
        return w

    def bhb(u):
        au = st(A, u, lower=False)
        w = knm_t_knm(st(T, au, lower=False), np.zeros((n, u.shape[1]))) / n
        return st(A, st(T, w, trans='T', lower=False) + lam * au, trans='T', lower=False)

    r = st(A, st(T, knm_t_knm(np.zeros((m, y.shape[1])), y / n), trans='T', lower=False),
           trans='T', lower=False)
    beta = np.zeros_like(r)
    p = r.copy()
    rs_old = (r * r).sum(0)
    done = np.sqrt(rs_old) < tol
    for _ in range(maxiter):
        if done.all():
            break
        ap = bhb(p)
        for j in range(r.shape[1]):
            if done[j]:
                continue
            a = rs_old[j] / (p[:, j] @ ap[:, j])
            beta[:, j] += a * p[:, j]
            r[:, j] -= a * ap[:, j]
            rs_new = r[:, j] @ r[:, j]
            if np.sqrt(rs_new) < tol:
                done[j] = True
            p[:, j] = r[:, j] + rs_new / rs_old[j] * p[:, j]
            rs_old[j] = rs_new
    return st(T, st(A, beta, lower=False), lower=False)


def rls_whitened(x, y, lam):
    """Box-refinement RLS (R-CNN / online-detection): whiten centred targets, bias column,
    Cholesky solve."""
    mu = y.mean(0)
    yc = y - mu
    s = yc.T @ yc / yc.shape[0]
    d, v = np.linalg.eigh(s)
    d = np.maximum(d, 0) + 0.001
    t = v @ np.diag(1 / np.sqrt(d)) @ v.T
    t_inv = v @ np.diag(np.sqrt(d)) @ v.T
    xb = np.hstack([x, np.ones((x.shape[0], 1))])
    g = xb.T @ xb + lam * np.eye(xb.shape[1])
    r = np.linalg.cholesky(g)
    w = np.linalg.solve(r.T, np.linalg.solve(r, xb.T @ (yc @ t)))
    return lambda xt: np.hstack([xt, np.ones((xt.shape[0], 1))]) @ w @ t_inv + mu

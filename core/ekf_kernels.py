"""Compiled arithmetic of the hand EKF (see core/ekf.py for the model and the decisions).

In place on float64 arrays: x (10,), P (10, 10). Compiled because for 10x10 matrices Python's per-call
overhead, not the ~10 kflop, is the cost (numpy: ~70 us per predict+update; compiled: a few us).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from core.jit import jit

FloatArray = NDArray[np.float64]


@jit
def dcm(x: FloatArray) -> FloatArray:
    """R(q) = C_b^n of x's quaternion (the transpose of eq. 7)."""
    q0, q1, q2, q3 = x[6], x[7], x[8], x[9]
    R = np.empty((3, 3))
    R[0, 0] = 1.0 - 2.0 * (q2 * q2 + q3 * q3)
    R[0, 1] = 2.0 * (q1 * q2 - q0 * q3)
    R[0, 2] = 2.0 * (q1 * q3 + q0 * q2)
    R[1, 0] = 2.0 * (q1 * q2 + q0 * q3)
    R[1, 1] = 1.0 - 2.0 * (q1 * q1 + q3 * q3)
    R[1, 2] = 2.0 * (q2 * q3 - q0 * q1)
    R[2, 0] = 2.0 * (q1 * q3 - q0 * q2)
    R[2, 1] = 2.0 * (q2 * q3 + q0 * q1)
    R[2, 2] = 1.0 - 2.0 * (q1 * q1 + q2 * q2)
    return R


@jit
def right_mul(A: FloatArray, r0: int, c0: int, p0: float, p1: float, p2: float, p3: float, k: float) -> None:
    """A[r0:r0+4, c0:c0+4] = k M(p), where q (x) p = M(p) q (Hamilton product)."""
    m = ((p0, -p1, -p2, -p3), (p1, p0, p3, -p2), (p2, -p3, p0, p1), (p3, p2, -p1, p0))
    for i in range(4):
        for j in range(4):
            A[r0 + i, c0 + j] = k * m[i][j]


@jit
def set4(A: FloatArray, r: int, a: float, b: float, c: float, d: float) -> None:
    A[r, 6], A[r, 7], A[r, 8], A[r, 9] = a, b, c, d


@jit
def symmetrise(P: FloatArray) -> FloatArray:
    for i in range(P.shape[0]):
        for j in range(i):
            s = 0.5 * (P[i, j] + P[j, i])
            P[i, j] = s
            P[j, i] = s
    return P


@jit
def dynamics(x: FloatArray, f: FloatArray, w: FloatArray, gz: float, A: FloatArray, xdot: FloatArray) -> None:
    """Continuous Jacobian A (eq. 9, 10x10, overwritten) and the p, v rows of f(x, u) (eq. 4-5)."""
    v0, v1, v2, q0, q1, q2, q3 = x[3], x[4], x[5], x[6], x[7], x[8], x[9]
    w0, w1, w2 = w[0], w[1], w[2]
    R = dcm(x)
    A[:, :] = 0.0
    A[0:3, 3:6] = R
    # d(R(q) v)/dq
    set4(A, 0, -2 * q3 * v1 + 2 * q2 * v2, 2 * q2 * v1 + 2 * q3 * v2,
           -4 * q2 * v0 + 2 * q1 * v1 + 2 * q0 * v2, -4 * q3 * v0 - 2 * q0 * v1 + 2 * q1 * v2)
    set4(A, 1, 2 * q3 * v0 - 2 * q1 * v2, 2 * q2 * v0 - 4 * q1 * v1 - 2 * q0 * v2,
           2 * q1 * v0 + 2 * q3 * v2, 2 * q0 * v0 - 4 * q3 * v1 + 2 * q2 * v2)
    set4(A, 2, -2 * q2 * v0 + 2 * q1 * v1, 2 * q3 * v0 + 2 * q0 * v1 - 4 * q1 * v2,
           -2 * q0 * v0 + 2 * q3 * v1 - 4 * q2 * v2, 2 * q1 * v0 + 2 * q2 * v1)
    # -[w x]
    A[3, 4], A[3, 5], A[4, 3], A[4, 5], A[5, 3], A[5, 4] = w2, -w1, -w2, w0, w1, -w0
    # d(R(q)^T g_n)/dq with g_n = (0, 0, gz)
    g2 = 2.0 * gz
    set4(A, 3, -g2 * q2, g2 * q3, -g2 * q0, g2 * q1)
    set4(A, 4, g2 * q1, g2 * q0, g2 * q3, g2 * q2)
    set4(A, 5, 0.0, -2.0 * g2 * q1, -2.0 * g2 * q2, 0.0)
    # q_dot = 1/2 q (x) (0, w)
    right_mul(A, 6, 6, 0.0, w0, w1, w2, 0.5)
    for i in range(3):
        xdot[i] = R[i, 0] * v0 + R[i, 1] * v1 + R[i, 2] * v2
    xdot[3] = f[0] + R[2, 0] * gz - (w1 * v2 - w2 * v1)
    xdot[4] = f[1] + R[2, 1] * gz - (w2 * v0 - w0 * v2)
    xdot[5] = f[2] + R[2, 2] * gz - (w0 * v1 - w1 * v0)


@jit
def normalise_q(x: FloatArray) -> None:
    n = math.sqrt(x[6] * x[6] + x[7] * x[7] + x[8] * x[8] + x[9] * x[9])
    x[6:10] /= n


@jit
def sandwich(F: FloatArray, P: FloatArray, qd: FloatArray) -> FloatArray:
    """F P F^T + diag(qd), exactly symmetric."""
    out = F @ P @ F.T
    for i in range(10):
        out[i, i] += qd[i]
    return symmetrise(out)


@jit
def step(x: FloatArray, f: FloatArray, w: FloatArray, dt: float, gz: float) -> FloatArray:
    """Nonlinear propagation of x over dt (in place); returns F = I + A dt with the exact quaternion block
    (q_{k+1} = q_k (x) exp(w dt / 2), linear in q_k), projected on the tangent space of unit q."""
    A = np.empty((10, 10))
    xdot = np.empty(6)
    dynamics(x, f, w, gz, A, xdot)
    F = np.eye(10) + A * dt
    wn = math.sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2])
    half = 0.5 * wn * dt
    k = 0.5 * dt if wn < 1e-12 else math.sin(half) / wn
    e0, e1, e2, e3 = math.cos(half), k * w[0], k * w[1], k * w[2]
    right_mul(F, 6, 6, e0, e1, e2, e3, 1.0)
    q0, q1, q2, q3 = x[6], x[7], x[8], x[9]
    x[6] = q0 * e0 - q1 * e1 - q2 * e2 - q3 * e3
    x[7] = q0 * e1 + q1 * e0 + q2 * e3 - q3 * e2
    x[8] = q0 * e2 - q1 * e3 + q2 * e0 + q3 * e1
    x[9] = q0 * e3 + q1 * e2 - q2 * e1 + q3 * e0
    normalise_q(x)
    x[0:6] += xdot * dt
    # q lives on the unit sphere: F is the Jacobian of the step with q normalised on the way in and out,
    # so the radial direction (no degree of freedom) carries no spurious information (NEES test).
    pin = np.eye(4) - np.outer(np.array([q0, q1, q2, q3]), np.array([q0, q1, q2, q3]))
    pout = np.eye(4) - np.outer(x[6:10], x[6:10])
    F[:, 6:10] = F[:, 6:10].copy() @ pin
    F[6:10, :] = pout @ F[6:10, :].copy()
    return F


@jit
def predict_discrete(x: FloatArray, P: FloatArray, f: FloatArray, w: FloatArray, dt: float, gz: float,
                     qd: FloatArray) -> FloatArray:
    """The discrete EKF's prediction: x in place, returns F P F^T + Q."""
    return sandwich(step(x, f, w, dt, gz), P, qd)


@jit
def predict_paper(x: FloatArray, P: FloatArray, f: FloatArray, w: FloatArray, dt: float, gz: float,
                  qd: FloatArray) -> FloatArray:
    """Sec. 3.1's prediction steps (1)-(5) literally: x += A x dt, normalise q, P = A P A^T + Q."""
    A = np.empty((10, 10))
    xdot = np.empty(6)
    dynamics(x, f, w, gz, A, xdot)
    x[:] = x + (A @ x) * dt
    normalise_q(x)
    return sandwich(A, P, qd)


@jit
def cholesky_solve(S: FloatArray, B: FloatArray) -> bool:
    """Solve S X = B in place (S symmetric positive definite, overwritten by its Cholesky factor)."""
    n = S.shape[0]
    for j in range(n):
        d = S[j, j]
        for k in range(j):
            d -= S[j, k] * S[j, k]
        if not d > 0.0:
            return False
        d = math.sqrt(d)
        S[j, j] = d
        for i in range(j + 1, n):
            s = S[i, j]
            for k in range(j):
                s -= S[i, k] * S[j, k]
            S[i, j] = s / d
    m = B.shape[1]
    for c in range(m):
        for i in range(n):
            s = B[i, c]
            for k in range(i):
                s -= S[i, k] * B[k, c]
            B[i, c] = s / S[i, i]
        for i in range(n - 1, -1, -1):
            s = B[i, c]
            for k in range(i + 1, n):
                s -= S[k, i] * B[k, c]
            B[i, c] = s / S[i, i]
    return True


@jit
def update(x: FloatArray, P: FloatArray, z: FloatArray, r: FloatArray, joseph: bool
           ) -> tuple[float, FloatArray]:
    """Measurement y = x (H = I) with noise diag(r); x in place. Returns (NIS, new P); NIS = -1 if S is
    not positive definite (state and P then unchanged). joseph=False is the paper's P - K H P."""
    if z[6] * x[6] + z[7] * x[7] + z[8] * x[8] + z[9] * x[9] < 0.0:  # q and -q: the same attitude
        z = z.copy()
        z[6:10] = -z[6:10]
    e = z - x
    S = P.copy()
    for i in range(10):
        S[i, i] += r[i]
    B = np.empty((10, 11))
    B[:, 0:10] = P
    B[:, 10] = e
    if not cholesky_solve(S, B):
        return -1.0, P
    K = B[:, 0:10].T.copy()  # P S^-1 (P and S symmetric)
    nis = 0.0
    for i in range(10):
        nis += e[i] * B[i, 10]
    x += K @ e
    if not joseph:
        return nis, P - K @ P
    normalise_q(x)
    IK = np.eye(10) - K
    KR = K * r
    Pn = IK @ P @ IK.T + KR @ K.T
    return nis, symmetrise(Pn)

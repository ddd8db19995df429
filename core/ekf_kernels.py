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
def qmat(p0: float, p1: float, p2: float, p3: float, left: bool) -> FloatArray:
    """The 4x4 matrix of a Hamilton product with p: p (x) q = L(p) q (left), q (x) p = M(p) q (right)."""
    s = 1.0 if left else -1.0
    m = np.empty((4, 4))
    m[0, 0], m[0, 1], m[0, 2], m[0, 3] = p0, -p1, -p2, -p3
    m[1, 0], m[1, 1], m[1, 2], m[1, 3] = p1, p0, -s * p3, s * p2
    m[2, 0], m[2, 1], m[2, 2], m[2, 3] = p2, s * p3, p0, -s * p1
    m[3, 0], m[3, 1], m[3, 2], m[3, 3] = p3, -s * p2, s * p1, p0
    return m


@jit
def dcm_dq(x: FloatArray) -> FloatArray:
    """dR/dq of R(q) as written in dcm (q not normalised, as the paper's A differentiates eq. 7): 3x3x4."""
    q0, q1, q2, q3 = 2.0 * x[6], 2.0 * x[7], 2.0 * x[8], 2.0 * x[9]
    d = np.empty((3, 3, 4))
    d[0, 0, 0], d[0, 0, 1], d[0, 0, 2], d[0, 0, 3] = 0.0, 0.0, -2 * q2, -2 * q3
    d[0, 1, 0], d[0, 1, 1], d[0, 1, 2], d[0, 1, 3] = -q3, q2, q1, -q0
    d[0, 2, 0], d[0, 2, 1], d[0, 2, 2], d[0, 2, 3] = q2, q3, q0, q1
    d[1, 0, 0], d[1, 0, 1], d[1, 0, 2], d[1, 0, 3] = q3, q2, q1, q0
    d[1, 1, 0], d[1, 1, 1], d[1, 1, 2], d[1, 1, 3] = 0.0, -2 * q1, 0.0, -2 * q3
    d[1, 2, 0], d[1, 2, 1], d[1, 2, 2], d[1, 2, 3] = -q1, -q0, q3, q2
    d[2, 0, 0], d[2, 0, 1], d[2, 0, 2], d[2, 0, 3] = -q2, q3, -q0, q1
    d[2, 1, 0], d[2, 1, 1], d[2, 1, 2], d[2, 1, 3] = q1, q0, q3, q2
    d[2, 2, 0], d[2, 2, 1], d[2, 2, 2], d[2, 2, 3] = 0.0, -2 * q1, -2 * q2, 0.0
    return d


@jit
def symmetrise(P: FloatArray) -> FloatArray:
    for i in range(P.shape[0]):
        for j in range(i):
            s = 0.5 * (P[i, j] + P[j, i])
            P[i, j] = s
            P[j, i] = s
    return P


@jit
def dynamics(x: FloatArray, f: FloatArray, w: FloatArray, wb: FloatArray, gz: float, A: FloatArray,
             xdot: FloatArray) -> None:
    """Continuous Jacobian A (eq. 9, 10x10, overwritten) and the p, v rows of f(x, u) (eq. 4-5), in a base
    frame turning at wb (its own frame, rad/s; zero: the paper's inertial base):
        p_dot = R v,  v_dot = f + R^T g_n - (w + R^T wb) x v - R^T (wb x (wb x p)),
        q_dot = 1/2 q (x) (0, w) - 1/2 (0, wb) (x) q
    (the gyro measures the hand's rotation in the world, the linkage its rotation relative to the base;
    the velocity terms are the Coriolis and centripetal accelerations of the turning frame)."""
    v0, v1, v2 = x[3], x[4], x[5]
    R = dcm(x)
    dR = dcm_dq(x)
    b0 = R[0, 0] * wb[0] + R[1, 0] * wb[1] + R[2, 0] * wb[2]  # b = R^T wb, the base's rate in the body frame
    b1 = R[0, 1] * wb[0] + R[1, 1] * wb[1] + R[2, 1] * wb[2]
    b2 = R[0, 2] * wb[0] + R[1, 2] * wb[1] + R[2, 2] * wb[2]
    u0, u1, u2 = w[0] + b0, w[1] + b1, w[2] + b2
    # gc = g_n - wb x (wb x p) = g_n + |wb|^2 p - (wb . p) wb, and d(gc)/dp = |wb|^2 I - wb wb^T
    ww = wb[0] * wb[0] + wb[1] * wb[1] + wb[2] * wb[2]
    wp = wb[0] * x[0] + wb[1] * x[1] + wb[2] * x[2]
    gc = np.empty(3)
    for i in range(3):
        gc[i] = ww * x[i] - wp * wb[i]
    gc[2] += gz
    A[:, :] = 0.0
    for i in range(3):
        for j in range(3):
            A[i, 3 + j] = R[i, j]
            s = 0.0
            for m in range(3):
                s += R[m, i] * ((ww if m == j else 0.0) - wb[m] * wb[j])
            A[3 + i, j] = s  # d(R^T gc)/dp
    A[3, 4], A[3, 5], A[4, 3], A[4, 5], A[5, 3], A[5, 4] = u2, -u1, -u2, u0, u1, -u0  # -[u x]
    for k in range(4):
        d0 = d1 = d2 = 0.0  # d(R^T wb)/dq_k
        for i in range(3):
            rv = 0.0
            rg = 0.0
            for j in range(3):
                rv += dR[i, j, k] * x[3 + j]
                rg += dR[j, i, k] * gc[j]
            A[i, 6 + k] = rv  # d(R v)/dq
            A[3 + i, 6 + k] = rg  # d(R^T gc)/dq
        for j in range(3):
            d0 += dR[j, 0, k] * wb[j]
            d1 += dR[j, 1, k] * wb[j]
            d2 += dR[j, 2, k] * wb[j]
        A[3, 6 + k] += v1 * d2 - v2 * d1  # -d(b x v)/dq = v x db/dq
        A[4, 6 + k] += v2 * d0 - v0 * d2
        A[5, 6 + k] += v0 * d1 - v1 * d0
    # q_dot = 1/2 q (x) (0, w) - 1/2 (0, wb) (x) q
    Mw = qmat(0.0, w[0], w[1], w[2], False)
    Lb = qmat(0.0, wb[0], wb[1], wb[2], True)
    for i in range(4):
        for j in range(4):
            A[6 + i, 6 + j] = 0.5 * (Mw[i, j] - Lb[i, j])
    for i in range(3):
        xdot[i] = R[i, 0] * v0 + R[i, 1] * v1 + R[i, 2] * v2
    xdot[3] = R[0, 0] * gc[0] + R[1, 0] * gc[1] + R[2, 0] * gc[2] - (u1 * v2 - u2 * v1) + f[0]
    xdot[4] = R[0, 1] * gc[0] + R[1, 1] * gc[1] + R[2, 1] * gc[2] - (u2 * v0 - u0 * v2) + f[1]
    xdot[5] = R[0, 2] * gc[0] + R[1, 2] * gc[1] + R[2, 2] * gc[2] - (u0 * v1 - u1 * v0) + f[2]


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
def half_turn(w: FloatArray, dt: float) -> FloatArray:
    """exp(w dt / 2): the unit quaternion of a rotation by w dt."""
    wn = math.sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2])
    half = 0.5 * wn * dt
    k = 0.5 * dt if wn < 1e-12 else math.sin(half) / wn
    return np.array([math.cos(half), k * w[0], k * w[1], k * w[2]])


@jit
def step(x: FloatArray, f: FloatArray, w: FloatArray, wb: FloatArray, dt: float, gz: float) -> FloatArray:
    """Nonlinear propagation of x over dt (in place); returns F = I + A dt with the exact quaternion block
    (q_{k+1} = exp(-wb dt / 2) (x) q_k (x) exp(w dt / 2), linear in q_k, exact for constant rates),
    projected on the tangent space of unit q."""
    A = np.empty((10, 10))
    xdot = np.empty(6)
    dynamics(x, f, w, wb, gz, A, xdot)
    F = np.eye(10) + A * dt
    e = half_turn(w, dt)
    eb = half_turn(-wb, dt)
    Fq = qmat(eb[0], eb[1], eb[2], eb[3], True) @ qmat(e[0], e[1], e[2], e[3], False)
    F[6:10, 6:10] = Fq
    q = x[6:10].copy()
    x[6:10] = Fq @ q
    normalise_q(x)
    x[0:6] += xdot * dt
    # q lives on the unit sphere: F is the Jacobian of the step with q normalised on the way in and out,
    # so the radial direction (no degree of freedom) carries no spurious information (NEES test).
    pin = np.eye(4) - np.outer(q, q)
    pout = np.eye(4) - np.outer(x[6:10], x[6:10])
    F[:, 6:10] = F[:, 6:10].copy() @ pin
    F[6:10, :] = pout @ F[6:10, :].copy()
    return F


@jit
def predict_discrete(x: FloatArray, P: FloatArray, f: FloatArray, w: FloatArray, wb: FloatArray, dt: float,
                     gz: float, qd: FloatArray) -> FloatArray:
    """The discrete EKF's prediction: x in place, returns F P F^T + Q."""
    return sandwich(step(x, f, w, wb, dt, gz), P, qd)


@jit
def predict_paper(x: FloatArray, P: FloatArray, f: FloatArray, w: FloatArray, wb: FloatArray, dt: float,
                  gz: float, qd: FloatArray) -> FloatArray:
    """Sec. 3.1's prediction steps (1)-(5) literally: x += A x dt, normalise q, P = A P A^T + Q."""
    A = np.empty((10, 10))
    xdot = np.empty(6)
    dynamics(x, f, w, wb, gz, A, xdot)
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

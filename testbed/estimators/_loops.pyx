# cython: language_level=3, boundscheck=False, wraparound=False, initializedcheck=False
# cython: cdivision=True, nonecheck=False
"""Compiled record loops of the robot's three estimators (built by ``pip install``).

Each function is the loop of one estimator over a whole record, the arithmetic of its
numpy reference in :mod:`observer` (the same equations, the same order of the terms inside
each equation; matrix products summed left to right, so the numbers agree to rounding, not
bit for bit, with numpy's BLAS):

* :func:`ts_sector_loop`: the fuzzy observer (17) with the two sector rules and the weights
  from the estimate (:meth:`observer.FuzzyObserver.run` with
  :func:`testbed.robot.premise.premise_from_estimate`);
* :func:`ekf_robot_loop`: the robot's EKF with a linear output
  (:meth:`observer.ekf_fused.FusedLinearStep.run` with
  :class:`testbed.estimators.ekf_transition.RobotTransition`);
* :func:`kalman_loop`: the steady-state Kalman filter
  (:meth:`observer.steady_kalman.SteadyStateKalmanFilter.run`).

The callers (:mod:`testbed.estimators.compiled`) check every shape and value first, as the
reference does, and check the outputs for overflow after; these loops trust their inputs.
A non-finite number propagates (``sin(inf)`` is NaN here, as the reference returns NaN).
"""

from libc.math cimport cos, sin, M_PI

cdef enum:
    MAXN = 16  # the largest state or output count the fixed-size scratch arrays take

MAX_SIZE = MAXN


def ts_sector_loop(const double[:, :, ::1] dyn, const double[:, :, ::1] out,
                   const double[:, :, ::1] alg, const double[:, ::1] u,
                   const double[:, ::1] y, const double[::1] x0, int index, double lo,
                   double[:, ::1] X1, double[:, ::1] X2, double[:, ::1] Y,
                   double[:, ::1] MU, double[::1] x_next):
    """Eq. (17) over a record, two rules, ``mu_2 = clip((sinc(x[index]) - lo) / (1 - lo))``.

    ``dyn`` (2, n1, n1 + m + p) = ``[Qt Rt -W]``, ``out`` (2, p, n1 + m) = ``[Tt U]``,
    ``alg`` (2, n - r, n1 + m) = ``[Mt N]`` (the stacks of ``FuzzyObserver``); the rows of
    ``X1, X2, Y, MU`` and ``x_next`` are written.  A NaN in ``y`` is an unsampled channel
    (innovation 0).
    """
    cdef Py_ssize_t N = u.shape[0], m = u.shape[1], p = y.shape[1]
    cdef Py_ssize_t n1 = dyn.shape[1], nd = dyn.shape[2], na = alg.shape[1], no = n1 + m
    cdef Py_ssize_t k, r, c
    cdef double xu[3 * MAXN]
    cdef double x[MAXN]
    cdef double mu1, mu2, s, t, yv, e
    for c in range(n1):
        x[c] = x0[c]
    with nogil:
        for k in range(N):
            for c in range(n1):
                X1[k, c] = x[c]
                xu[c] = x[c]
            for c in range(m):
                xu[n1 + c] = u[k, c]
            yv = x[index] / M_PI  # premise_from_estimate: np.sinc's sin(pi y) / (pi y)
            t = M_PI * (yv if yv != 0 else 1.0e-20)
            mu2 = (sin(t) / t - lo) / (1.0 - lo)
            if mu2 < 0.0:
                mu2 = 0.0
            elif mu2 > 1.0:
                mu2 = 1.0
            mu1 = 1.0 - mu2
            MU[k, 0] = mu1
            MU[k, 1] = mu2
            for r in range(p):
                s = 0.0
                for c in range(no):
                    s = s + (mu1 * out[0, r, c] + mu2 * out[1, r, c]) * xu[c]
                Y[k, r] = s
                e = s - y[k, r]
                xu[no + r] = 0.0 if e != e else e
            for r in range(na):
                s = 0.0
                for c in range(no):
                    s = s + (mu1 * alg[0, r, c] + mu2 * alg[1, r, c]) * xu[c]
                X2[k, r] = s
            for r in range(n1):
                s = 0.0
                for c in range(nd):
                    s = s + (mu1 * dyn[0, r, c] + mu2 * dyn[1, r, c]) * xu[c]
                x[r] = s
    for c in range(n1):
        x_next[c] = x[c]


cdef int _invert(double* S, double* Sinv, Py_ssize_t q) noexcept nogil:
    """``Sinv = S^-1`` (q, q) by Gauss-Jordan with partial pivoting; 1 when singular.
    ``S`` is overwritten."""
    cdef Py_ssize_t i, j, col, piv
    cdef double best, a, f
    for i in range(q):
        for j in range(q):
            Sinv[i * q + j] = 1.0 if i == j else 0.0
    for col in range(q):
        piv = col
        best = abs(S[col * q + col])
        for i in range(col + 1, q):
            a = abs(S[i * q + col])
            if a > best:
                best, piv = a, i
        if best == 0.0:  # NaN propagates: the overflow check after the loop names it
            return 1
        if piv != col:
            for j in range(q):
                S[col * q + j], S[piv * q + j] = S[piv * q + j], S[col * q + j]
                Sinv[col * q + j], Sinv[piv * q + j] = Sinv[piv * q + j], Sinv[col * q + j]
        f = 1.0 / S[col * q + col]
        for j in range(q):
            S[col * q + j] *= f
            Sinv[col * q + j] *= f
        for i in range(q):
            if i != col:
                f = S[i * q + col]
                if f != 0.0:
                    for j in range(q):
                        S[i * q + j] -= f * S[col * q + j]
                        Sinv[i * q + j] -= f * Sinv[col * q + j]
    return 0


def ekf_robot_loop(const double[::1] rhs, double h, int substeps,
                   const Py_ssize_t[::1] entry_start, const Py_ssize_t[::1] monomial,
                   const double[::1] coefficient, const double[:, ::1] H,
                   const double[:, ::1] R, const double[:, ::1] Q, const double[:, ::1] u,
                   const double[:, ::1] y, const double[::1] x0, const double[:, ::1] P0,
                   double[:, ::1] X, double[:, ::1] Pd, double[::1] x_next):
    """The robot's EKF with ``y = H x`` over a record; returns -1, or the sample whose
    innovation covariance is singular.

    Per sample ``k`` (``FusedLinearStep``): the gain of the sampled channels ``s``,
    ``K = P H_s' S^-1`` with ``S = H_s P H_s' + R_ss``; ``Z = [I - K H | K]``;
    ``x+ = Z [x; y]``; the prediction ``x- = f(x+, u)`` by ``substeps`` classical RK4
    steps of ``h`` (``RobotTransition._rk4``, ``rhs = (k, B_m, K_tau, J_m, B_l, m g h,
    J_l)``), ``F`` the product of the substeps' Jacobians ``C_0 + sum_m monomial_m C_m``
    (the monomials 1, MONOMIALS): entry ``e`` of a substep's Jacobian is the sum over
    ``j in [entry_start[e], entry_start[e + 1])`` of ``monomial_value[monomial[j]] *
    coefficient[j]``, the nonzero coefficients only, in the monomials' order (46 of 288 on
    the robot: the dense sum, less its exact zeros); ``P- = (F Z) blockdiag(P, R) (F Z)' + Q``,
    symmetrised.  ``X`` and ``Pd`` get ``x_{k|k-1}`` and the diagonal of ``P_{k|k-1}``.
    """
    cdef Py_ssize_t N = u.shape[0], n = x0.shape[0], p = H.shape[0], nz = n + p
    cdef Py_ssize_t k, i, j, l, a, b, q, sub
    cdef double P[MAXN * MAXN]
    cdef double Z[MAXN * 2 * MAXN]
    cdef double M[MAXN * 2 * MAXN]
    cdef double MB[MAXN * 2 * MAXN]
    cdef double K[MAXN * MAXN]
    cdef double HP[MAXN * MAXN]
    cdef double S[MAXN * MAXN]
    cdef double Sinv[MAXN * MAXN]
    cdef double F[MAXN * MAXN]
    cdef double Fn[MAXN * MAXN]
    cdef double J[MAXN * MAXN]
    cdef double x[MAXN]
    cdef double xp[MAXN]
    cdef double xy[2 * MAXN]
    cdef double mono[8]
    cdef Py_ssize_t chan[MAXN]
    cdef Py_ssize_t singular = -1
    cdef double kk = rhs[0], dm = rhs[1], gear = rhs[2], jm = rhs[3], dl = rhs[4]
    cdef double mgh = rhs[5], jl = rhs[6]
    cdef double s0, s1, s2, s3, v, gv, hh = 0.5 * h, h6 = h / 6.0, sp
    cdef double p2, p3, b0, b1, b2, b3, q2, q3, t0, t1, t2, t3, c0, c1, c2, c3
    cdef double r2, r3, e0, e1, e2, e3, w2, w3, g1, g2, g3, g4, acc
    for i in range(n):
        x[i] = x0[i]
        for j in range(n):
            P[i * n + j] = P0[i, j]
    with nogil:
        for k in range(N):
            for i in range(n):
                X[k, i] = x[i]
                Pd[k, i] = P[i * n + i]
            # the sampled channels and [x; y] (unsampled: 0)
            q = 0
            for i in range(n):
                xy[i] = x[i]
            for j in range(p):
                if y[k, j] == y[k, j]:
                    chan[q] = j
                    q += 1
                    xy[n + j] = y[k, j]
                else:
                    xy[n + j] = 0.0
            # Z = [I | 0] - K [H | -I], K = (H_s P)' S^-1 in the sampled columns
            for i in range(n):
                for j in range(nz):
                    Z[i * nz + j] = 1.0 if i == j else 0.0
            if q > 0:
                for a in range(q):
                    for j in range(n):
                        acc = 0.0
                        for l in range(n):
                            acc = acc + H[chan[a], l] * P[l * n + j]
                        HP[a * n + j] = acc
                for a in range(q):
                    for b in range(q):
                        acc = 0.0
                        for l in range(n):
                            acc = acc + HP[a * n + l] * H[chan[b], l]
                        S[a * q + b] = acc + R[chan[a], chan[b]]
                if _invert(S, Sinv, q):
                    singular = k
                    break
                for i in range(n):
                    for b in range(q):
                        acc = 0.0
                        for a in range(q):
                            acc = acc + HP[a * n + i] * Sinv[a * q + b]
                        K[i * q + b] = acc
                for i in range(n):
                    for j in range(n):
                        acc = 0.0
                        for b in range(q):
                            acc = acc + K[i * q + b] * H[chan[b], j]
                        Z[i * nz + j] -= acc
                    for b in range(q):
                        Z[i * nz + n + chan[b]] += K[i * q + b]
            for i in range(n):
                acc = 0.0
                for j in range(nz):
                    acc = acc + Z[i * nz + j] * xy[j]
                xp[i] = acc
            # the prediction: RK4 in scalars, the Jacobian from the substeps' monomials
            s0, s1, s2, s3 = xp[0], xp[1], xp[2], xp[3]
            v = u[k, 0] + xp[4]
            gv = gear * v
            for sub in range(substeps):
                sp = kk * (s0 - s1)
                p2 = (-sp - dm * s2 + gv) / jm
                p3 = (sp - dl * s3 - mgh * sin(s1)) / jl
                b0 = s0 + hh * s2
                b1 = s1 + hh * s3
                b2 = s2 + hh * p2
                b3 = s3 + hh * p3
                sp = kk * (b0 - b1)
                q2 = (-sp - dm * b2 + gv) / jm
                q3 = (sp - dl * b3 - mgh * sin(b1)) / jl
                t0 = s2 + 2.0 * b2
                t1 = s3 + 2.0 * b3
                t2 = p2 + 2.0 * q2
                t3 = p3 + 2.0 * q3
                c0 = s0 + hh * b2
                c1 = s1 + hh * b3
                c2 = s2 + hh * q2
                c3 = s3 + hh * q3
                sp = kk * (c0 - c1)
                r2 = (-sp - dm * c2 + gv) / jm
                r3 = (sp - dl * c3 - mgh * sin(c1)) / jl
                t0 = t0 + 2.0 * c2
                t1 = t1 + 2.0 * c3
                t2 = t2 + 2.0 * r2
                t3 = t3 + 2.0 * r3
                e0 = s0 + h * c2
                e1 = s1 + h * c3
                e2 = s2 + h * r2
                e3 = s3 + h * r3
                sp = kk * (e0 - e1)
                w2 = (-sp - dm * e2 + gv) / jm
                w3 = (sp - dl * e3 - mgh * sin(e1)) / jl
                g1 = cos(s1)
                g2 = cos(b1)
                g3 = cos(c1)
                g4 = cos(e1)
                s0 = s0 + h6 * (t0 + e2)
                s1 = s1 + h6 * (t1 + e3)
                s2 = s2 + h6 * (t2 + w2)
                s3 = s3 + h6 * (t3 + w3)
                mono[0], mono[1], mono[2], mono[3] = 1.0, g1, g2, g3
                mono[4], mono[5], mono[6], mono[7] = g4, g1 * g3, g1 * g4, g2 * g4
                for i in range(n * n):
                    acc = 0.0
                    for a in range(entry_start[i], entry_start[i + 1]):
                        acc = acc + mono[monomial[a]] * coefficient[a]
                    J[i] = acc
                if sub == 0:
                    for i in range(n * n):
                        F[i] = J[i]
                else:  # F = J_sub F: the later substep on the left
                    for i in range(n):
                        for j in range(n):
                            acc = 0.0
                            for l in range(n):
                                acc = acc + J[i * n + l] * F[l * n + j]
                            Fn[i * n + j] = acc
                    for i in range(n * n):
                        F[i] = Fn[i]
            x[0], x[1], x[2], x[3] = s0, s1, s2, s3
            for i in range(4, n):
                x[i] = xp[i]
            # P- = M blockdiag(P, R) M' + Q with M = F Z, symmetrised
            for i in range(n):
                for j in range(nz):
                    acc = 0.0
                    for l in range(n):
                        acc = acc + F[i * n + l] * Z[l * nz + j]
                    M[i * nz + j] = acc
            for i in range(n):
                for j in range(n):
                    acc = 0.0
                    for l in range(n):
                        acc = acc + M[i * nz + l] * P[l * n + j]
                    MB[i * nz + j] = acc
                for j in range(p):
                    acc = 0.0
                    for l in range(p):
                        acc = acc + M[i * nz + n + l] * R[l, j]
                    MB[i * nz + n + j] = acc
            for i in range(n):
                for j in range(n):
                    acc = 0.0
                    for l in range(nz):
                        acc = acc + MB[i * nz + l] * M[j * nz + l]
                    Fn[i * n + j] = acc + Q[i, j]
            for i in range(n):
                for j in range(n):
                    P[i * n + j] = (Fn[i * n + j] + Fn[j * n + i]) * 0.5
    for i in range(n):
        x_next[i] = x[i]
    return singular


def kalman_loop(const double[:, ::1] A, const double[:, ::1] B, const double[:, ::1] C,
                const double[:, ::1] D, const double[:, :, ::1] gains,
                const Py_ssize_t[::1] pattern, const double[:, ::1] u, const double[:, ::1] y,
                const double[::1] x0, double[:, ::1] X, double[:, ::1] Y,
                double[::1] x_next):
    """The steady-state Kalman predictor over a record: ``X[k] = x``, ``y_pred = C x + D
    u_k``, ``x = A (x + G (y_k - y_pred)) + B u_k`` with ``G = gains[pattern[k]]`` (n, p),
    the gain of sample ``k``'s sampled channels in their columns and zeros elsewhere (the
    unsampled innovations are 0).
    """
    cdef Py_ssize_t N = u.shape[0], m = u.shape[1], p = C.shape[0], n = A.shape[0]
    cdef Py_ssize_t k, i, j, g
    cdef double x[MAXN]
    cdef double xc[MAXN]
    cdef double e[MAXN]
    cdef double acc
    for i in range(n):
        x[i] = x0[i]
    with nogil:
        for k in range(N):
            g = pattern[k]
            for i in range(n):
                X[k, i] = x[i]
            for j in range(p):
                acc = 0.0
                for i in range(n):
                    acc = acc + C[j, i] * x[i]
                for i in range(m):
                    acc = acc + D[j, i] * u[k, i]
                Y[k, j] = acc
                e[j] = y[k, j] - acc
                if e[j] != e[j]:
                    e[j] = 0.0
            for i in range(n):
                acc = 0.0
                for j in range(p):
                    acc = acc + gains[g, i, j] * e[j]
                xc[i] = x[i] + acc
            for i in range(n):
                acc = 0.0
                for j in range(n):
                    acc = acc + A[i, j] * xc[j]
                for j in range(m):
                    acc = acc + B[i, j] * u[k, j]
                x[i] = acc
    for i in range(n):
        x_next[i] = x[i]

#!/usr/bin/env python3
"""Independent reference implementation of the multi-unit RIS array model.

Derived from the paper (Sections 2-4, Eqs. 1-21) and the conventions and errata of docs/model.md only.
Plain Python floats; the 3x3 system of Eq. (11) is solved by Gaussian elimination with
partial pivoting.

State (Eq. 15): x = [ux, uy, theta, vx, vy, omega, r1x, r1y, ..., rnx, rny].
"""
import math

DEFAULTS = dict(m=705.0, R=0.127, s=0.095, r_o=0.09, s_o=100.0,
                l_x=0.57, l_y=1.10, g=9.81, damping_scale=1.0)


# ----------------------------------------------------------------------------- geometry
def corner_weights(ex, ey, lx, ly):
    """Eq. (6): bilinear weights for corners (x-,y-), (x-,y+), (x+,y-), (x+,y+)."""
    epx, epy = ex / lx, ey / ly
    # 1/4 [[1,-2,-2,4],[1,-2,2,-4],[1,2,-2,-4],[1,2,2,4]] . [1, epx, epy, epx*epy]
    rows = [(1, -2, -2, 4), (1, -2, 2, -4), (1, 2, -2, -4), (1, 2, 2, 4)]
    vec = (1.0, epx, epy, epx * epy)
    a = [sum(c * v for c, v in zip(row, vec)) / 4.0 for row in rows]
    if abs(epx) > 0.5 or abs(epy) > 0.5:
        raise ValueError("eccentricity outside the supporting planks: weights negative")
    return a


def damping_coeff(mi):
    """Eq. (14), N s/m with m_i in kg."""
    if mi <= 160.0:
        return 0.000229 * (4.0 * mi) ** 2 + 0.02884 * (4.0 * mi)
    return 1.288 * mi - 93.80


class Model:
    """The array of N cabinets of mass m at eccentricity (ex, ey); or, with ``cabinets`` a
    list of (m_j, ex_j, ey_j), of those cabinets one by one (N = its length)."""

    def __init__(self, N, ex=0.0, ey=0.0, cabinets=None, **kw):
        p = dict(DEFAULTS)
        p.update(kw)
        self.p = p
        if cabinets is None:
            cabinets = [(p["m"], ex, ey)] * N
        self.N = N = len(cabinets)
        self.n = 2 * (N + 1)
        lx, ly, g = p["l_x"], p["l_y"], p["g"]
        self.xi = []
        for j in range(1, N + 2):
            xj = (j - 1 - N / 2.0) * lx
            self.xi.append((xj, -ly / 2.0))   # bearing 2j-1
            self.xi.append((xj, +ly / 2.0))   # bearing 2j
        # each cabinet's weight shared over its four bearings, Eqs. (6) and (8)
        self.mi = [0.0] * self.n
        for j, (mj, exj, eyj) in enumerate(cabinets, start=1):
            a = corner_weights(exj, eyj, lx, ly)
            for k, idx in enumerate((2 * j - 1, 2 * j, 2 * j + 1, 2 * j + 2)):
                self.mi[idx - 1] += mj * a[k]
        self.cabinets = list(cabinets)
        self.weight = [g * mi for mi in self.mi]
        self.c = [p["damping_scale"] * damping_coeff(mi) for mi in self.mi]
        self.M = sum(mj for mj, _, _ in cabinets)
        self.IO = sum(mi * (x * x + y * y) for mi, (x, y) in zip(self.mi, self.xi))
        # centre of mass from the bearing masses (for uniform cabinets, their (ex, ey))
        self.e = (sum(mi * x for mi, (x, _) in zip(self.mi, self.xi)) / self.M,
                  sum(mi * y for mi, (_, y) in zip(self.mi, self.xi)) / self.M)
        R, s = p["R"], p["s"]
        self.r1 = R * math.sin(math.atan(s))

    # ------------------------------------------------------------------------- bowl
    def grad(self, vx, vy):
        """Vector gradient eta'(|v|) v_hat, Eq. (13)."""
        p = self.p
        R, s, ro, so = p["R"], p["s"], p["r_o"], p["s_o"]
        r = math.hypot(vx, vy)
        if r <= self.r1:
            d = math.sqrt(R * R - r * r)
            return vx / d, vy / d
        k = s if r <= ro else so * (r - ro) + s
        return k * vx / r, k * vy / r

    def eta(self, r):
        """Bowl height (integral of Eq. 13, eta(0) = 0), for the potential energy."""
        p = self.p
        R, s, ro, so = p["R"], p["s"], p["r_o"], p["s_o"]
        r1 = self.r1
        if r <= r1:
            return R - math.sqrt(R * R - r * r)
        h1 = R - math.sqrt(R * R - r1 * r1)
        if r <= ro:
            return h1 + s * (r - r1)
        return h1 + s * (ro - r1) + s * (r - ro) + 0.5 * so * (r - ro) ** 2

    def eta_prime(self, r):
        p = self.p
        R, s, ro, so = p["R"], p["s"], p["r_o"], p["s_o"]
        if r <= self.r1:
            return r / math.sqrt(R * R - r * r)
        if r <= ro:
            return s
        return so * (r - ro) + s

    # ------------------------------------------------------------------------- kinematics
    def unpack(self, x):
        u = (x[0], x[1]); th = x[2]; v = (x[3], x[4]); w = x[5]
        r = [(x[6 + 2 * i], x[7 + 2 * i]) for i in range(self.n)]
        return u, th, v, w, r

    def q_vec(self, u, th, ri, xi):
        """q_i = p_i - r_i, p_i = u + (R_th - I) xi_i."""
        c, s = math.cos(th), math.sin(th)
        px = u[0] + (c - 1.0) * xi[0] - s * xi[1]
        py = u[1] + s * xi[0] + (c - 1.0) * xi[1]
        return px - ri[0], py - ri[1]

    def ball_rates(self, u, th, v, w, r):
        """Eq. (2): rdot_i = 1/2 [udot + thetadot D (xi_i + r_i - u)], D = [[0,-1],[1,0]]."""
        out = []
        for xi, ri in zip(self.xi, r):
            wx = xi[0] + ri[0] - u[0]
            wy = xi[1] + ri[1] - u[1]
            out.append((0.5 * (v[0] - w * wy), 0.5 * (v[1] + w * wx)))
        return out

    def mass_matrix(self, th):
        ex, ey = self.e
        c, s = math.cos(th), math.sin(th)
        Rex, Rey = c * ex - s * ey, s * ex + c * ey     # R_th e
        DRex, DRey = -Rey, Rex                         # D R_th e
        M = self.M
        return [[M, 0.0, M * DRex], [0.0, M, M * DRey], [M * DRex, M * DRey, self.IO]], (Rex, Rey), (DRex, DRey)

    def xdot(self, x, ag):
        u, th, v, w, r = self.unpack(x)
        rd = self.ball_rates(u, th, v, w, r)
        A, Re, DRe = self.mass_matrix(th)
        M = self.M
        # RHS = -[M I; M (DRe)^T] ag + [M w^2 R e; 0] - 1/2 sum [I; w_i^T D^T] F_i
        rhs = [-M * ag[0] + M * w * w * Re[0],
               -M * ag[1] + M * w * w * Re[1],
               -M * (DRe[0] * ag[0] + DRe[1] * ag[1])]
        for i in range(self.n):
            xi, ri = self.xi[i], r[i]
            qx, qy = self.q_vec(u, th, ri, xi)
            gLx, gLy = self.grad(ri[0], ri[1])
            gUx, gUy = self.grad(qx, qy)
            k = self.weight[i]
            Fx = self.c[i] * rd[i][0] + k * (gLx + gUx)
            Fy = self.c[i] * rd[i][1] + k * (gLy + gUy)
            wx = xi[0] + ri[0] - u[0]
            wy = xi[1] + ri[1] - u[1]
            # (w)^T D^T F = F^T D w = F . (-wy, wx)
            rhs[0] -= 0.5 * Fx
            rhs[1] -= 0.5 * Fy
            rhs[2] -= 0.5 * (Fx * (-wy) + Fy * wx)
        acc = gauss_solve(A, rhs)
        out = [v[0], v[1], w, acc[0], acc[1], acc[2]]
        for rdx, rdy in rd:
            out += [rdx, rdy]
        return out

    # ------------------------------------------------------------------------- outputs
    def energy(self, x):
        """T + V relative to the table (no ground motion)."""
        u, th, v, w, r = self.unpack(x)
        A, _, _ = self.mass_matrix(th)
        q = (v[0], v[1], w)
        T = 0.5 * sum(q[a] * A[a][b] * q[b] for a in range(3) for b in range(3))
        V = 0.0
        for i in range(self.n):
            qx, qy = self.q_vec(u, th, r[i], self.xi[i])
            V += self.weight[i] * (self.eta(math.hypot(*r[i])) + self.eta(math.hypot(qx, qy)))
        return T + V

    def cabinet_acc(self, x, ag, at_com=False):
        """Eq. (17) total acceleration of each cabinet, m/s^2."""
        xd = self.xdot(x, ag)
        th, w = x[2], x[5]
        c, s = math.cos(th), math.sin(th)
        lx = self.p["l_x"]
        out = []
        for j in range(1, self.N + 1):
            sx = (j - 1 - self.N / 2.0) * lx + lx / 2.0
            sy = 0.0
            if at_com:
                _, exj, eyj = self.cabinets[j - 1]
                sx += exj; sy += eyj
            Rpx, Rpy = -s * sx - c * sy, c * sx - s * sy      # R' s
            Rppx, Rppy = -(c * sx - s * sy), -(s * sx + c * sy)  # R'' s = -R s
            ax = ag[0] + xd[3] + xd[5] * Rpx + w * w * Rppx
            ay = ag[1] + xd[4] + xd[5] * Rpy + w * w * Rppy
            out.append((ax, ay))
        return out

    def theta_o(self):
        """The reading (docs/model.md) of Eq. (21)."""
        p = self.p
        return math.atan(2 * p["r_o"] / max(p["l_y"] / 2, self.N * p["l_x"] / 2))


def gauss_solve(A, b):
    n = len(b)
    M = [list(A[i]) + [b[i]] for i in range(n)]
    for k in range(n):
        piv = max(range(k, n), key=lambda i: abs(M[i][k]))
        M[k], M[piv] = M[piv], M[k]
        for i in range(k + 1, n):
            f = M[i][k] / M[k][k]
            for j in range(k, n + 1):
                M[i][j] -= f * M[k][j]
    x = [0.0] * n
    for i in range(n - 1, -1, -1):
        x[i] = (M[i][n] - sum(M[i][j] * x[j] for j in range(i + 1, n))) / M[i][i]
    return x


def rk4(model, x, dt, nsteps, ag=lambda t: (0.0, 0.0), t0=0.0, cb=None):
    t = t0
    for _ in range(nsteps):
        k1 = model.xdot(x, ag(t))
        k2 = model.xdot([a + 0.5 * dt * b for a, b in zip(x, k1)], ag(t + 0.5 * dt))
        k3 = model.xdot([a + 0.5 * dt * b for a, b in zip(x, k2)], ag(t + 0.5 * dt))
        k4 = model.xdot([a + dt * b for a, b in zip(x, k3)], ag(t + dt))
        x = [a + dt / 6.0 * (p1 + 2 * p2 + 2 * p3 + p4) for a, p1, p2, p3, p4 in zip(x, k1, k2, k3, k4)]
        t += dt
        if cb:
            cb(t, x)
    return x

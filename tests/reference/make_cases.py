import json, math, random
from ris_ref import Model
rng = random.Random(20240607)
eccs = [(0.0, 0.0), (0.05, -0.2), (0.0, 0.122), (-0.1, 0.36)]
kinds = ["centre", "cone", "lip", "near_zero"]
def rvec(lo, hi):
    rho = rng.uniform(lo, hi); ph = rng.uniform(0, 2*math.pi)
    return rho*math.cos(ph), rho*math.sin(ph)


def draw(m, kind, N):
    """A random state of `m` with its balls in region `kind`, and a floor acceleration."""
    n = m.n
    ok = False
    while not ok:
        if kind == "centre":
            u = rvec(0.0, 0.02); th = rng.uniform(-0.002, 0.002) / max(1, N/2)
            dmax = 0.001
            v = [rng.uniform(-0.2, 0.2) for _ in range(2)]; w = rng.uniform(-0.1, 0.1)
        elif kind == "cone":
            u = rvec(0.03, 0.17); th = rng.uniform(-0.02, 0.02) / max(1, N/2)
            dmax = 0.005
            v = [rng.uniform(-0.8, 0.8) for _ in range(2)]; w = rng.uniform(-0.5, 0.5)
        elif kind == "lip":
            u = rvec(0.15, 0.22); th = rng.uniform(-0.1, 0.1)
            dmax = 0.03
            v = [rng.uniform(-1.0, 1.0) for _ in range(2)]; w = rng.uniform(-1.0, 1.0)
        else:
            u = rvec(0.0, 2e-9); th = rng.uniform(-1e-9, 1e-9)
            dmax = 1e-9
            v = [rng.uniform(-1e-3, 1e-3) for _ in range(2)]; w = rng.uniform(-1e-3, 1e-3)
        r = []
        for xi in m.xi:
            px, py = m.q_vec(u, th, (0.0, 0.0), xi)
            d = rvec(0.0, dmax)
            r.append((0.5*px + d[0], 0.5*py + d[1]))
        rs = [math.hypot(*ri) for ri in r]
        qs = [math.hypot(*m.q_vec(u, th, ri, xi)) for ri, xi in zip(r, m.xi)]
        allv = rs + qs
        if kind == "centre": ok = max(allv) < m.r1 - 1e-4
        elif kind == "cone": ok = min(allv) > m.r1 + 1e-4 and max(allv) < 0.09 - 1e-4
        elif kind == "lip": ok = max(allv) > 0.09 + 1e-3
        else: ok = max(allv) < 3e-9
    x = [u[0], u[1], th, v[0], v[1], w] + [c for ri in r for c in ri]
    ag = [rng.uniform(-3, 3), rng.uniform(-3, 3)] if rng.random() < 0.7 else [0.0, 0.0]
    return x, ag, rs, qs


cases = []
for N in (1, 2, 3, 4, 8):
    for (ex, ey) in eccs:
        m = Model(N, ex, ey)
        for kind in kinds:
            x, ag, rs, qs = draw(m, kind, N)
            cases.append({"cabinets": N, "ex_m": ex, "ey_m": ey, "kind": kind,
                          "max_r_m": max(rs), "max_q_m": max(qs),
                          "state": x, "ag": ag, "xdot": m.xdot(x, ag)})
# a few special cases: exact zero state, zero state with ag, exactly r = 0 balls with q != 0
for N in (1, 2, 8):
    m = Model(N, 0.05, -0.2)
    x = [0.0]*(6+2*m.n)
    cases.append({"cabinets": N, "ex_m": 0.05, "ey_m": -0.2, "kind": "rest", "max_r_m": 0.0, "max_q_m": 0.0,
                  "state": x, "ag": [1.5, -2.0], "xdot": m.xdot(x, [1.5, -2.0])})
    x = [0.05, -0.03, 0.02, 0.1, 0.2, -0.05] + [0.0]*(2*m.n)
    qs = [math.hypot(*m.q_vec((x[0], x[1]), x[2], (0.0, 0.0), xi)) for xi in m.xi]
    cases.append({"cabinets": N, "ex_m": 0.05, "ey_m": -0.2, "kind": "r_exactly_zero", "max_r_m": 0.0, "max_q_m": max(qs),
                  "state": x, "ag": [0.0, 0.0], "xdot": m.xdot(x, [0.0, 0.0])})
# cabinets of their own masses (400-1100 kg) and eccentricities, listed one by one
for N in (1, 2, 3, 4, 8):
    listed = [(rng.uniform(400.0, 1100.0), rng.uniform(-0.25, 0.25), rng.uniform(-0.5, 0.5))
              for _ in range(N)]
    m = Model(N, cabinets=listed)
    for kind in kinds:
        x, ag, rs, qs = draw(m, kind, N)
        cases.append({"cabinets": N, "cabinet": [list(c) for c in listed], "kind": kind,
                      "max_r_m": max(rs), "max_q_m": max(qs),
                      "state": x, "ag": ag, "xdot": m.xdot(x, ag)})
# JSON via repr-exact floats (json uses repr for floats)
with open("cases.json", "w") as f:
    json.dump(cases, f, indent=1)
print(len(cases))
from collections import Counter
print(Counter((c["cabinets"]) for c in cases), Counter(c["kind"] for c in cases))
print("lip cases max_r/max_q:", [(round(c["max_r_m"],3), round(c["max_q_m"],3)) for c in cases if c["kind"]=="lip"][:6])
print("cone: ", [(round(c["max_r_m"],3), round(c["max_q_m"],3)) for c in cases if c["kind"]=="cone"][:6])
print("centre: ", max(c["max_r_m"] for c in cases if c["kind"]=="centre"), max(c["max_q_m"] for c in cases if c["kind"]=="centre"))

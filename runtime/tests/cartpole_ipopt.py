"""IPOPT reference for the cart-pole swing-up of runtime/tests/common/cartpole.rs.

The same discretised problem (RK4, N = 40, T = 2 s, same weights and bounds), the same trivial
initial guess (hanging down at rest, u = 0, zero multipliers), IPOPT with its exact Hessian and
default settings except tol = 1e-8. Prints the iteration count and the objective that
`runtime/tests/solver/sqp_cold_start.rs` compares against. Not part of the build:

    target/codegen-venv/bin/python runtime/tests/cartpole_ipopt.py   # or any python with casadi 3.7.2 ($MPC_CODEGEN_PYTHON)
"""
import math

import casadi as ca

N, T = 40, 2.0
TAU = T / N
MC, MP, L, G = 1.0, 0.3, 0.5, 9.81
F_MAX, P_MAX = 20.0, 1.5
Q = [1.0, 1.0, 0.1, 0.1]
R = 0.01
QN = [100.0, 100.0, 10.0, 10.0]
X_UP = [0.0, math.pi, 0.0, 0.0]


def ode(x, f):
    th, v, om = x[1], x[2], x[3]
    s, c = ca.sin(th), ca.cos(th)
    den = MC + MP * s * s
    pdd = (f + MP * s * (L * om * om + G * c)) / den
    thdd = (-f * c - MP * L * om * om * c * s - (MC + MP) * G * s) / (L * den)
    return ca.vertcat(v, om, pdd, thdd)


def rk4(x, f):
    k1 = ode(x, f)
    k2 = ode(x + 0.5 * TAU * k1, f)
    k3 = ode(x + 0.5 * TAU * k2, f)
    k4 = ode(x + TAU * k3, f)
    return x + TAU / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)


def main():
    xs = [ca.SX.sym(f"x{k}", 4) for k in range(N + 1)]
    us = [ca.SX.sym(f"u{k}", 1) for k in range(N)]
    w, lbw, ubw, g = [], [], [], []
    cost = 0
    for k in range(N + 1):
        w.append(xs[k])
        if k == 0:
            lbw += [0.0] * 4
            ubw += [0.0] * 4
        else:
            lbw += [-P_MAX] + [-ca.inf] * 3
            ubw += [P_MAX] + [ca.inf] * 3
        e = xs[k] - ca.DM(X_UP)
        if k < N:
            w.append(us[k])
            lbw.append(-F_MAX)
            ubw.append(F_MAX)
            cost += 0.5 * sum(Q[i] * e[i] ** 2 for i in range(4)) + 0.5 * R * us[k][0] ** 2
            g.append(rk4(xs[k], us[k][0]) - xs[k + 1])
        else:
            cost += 0.5 * sum(QN[i] * e[i] ** 2 for i in range(4))
    nlp = {"x": ca.vertcat(*w), "f": cost, "g": ca.vertcat(*g)}
    solver = ca.nlpsol("s", "ipopt", nlp, {"ipopt.tol": 1e-8, "ipopt.print_level": 0, "print_time": 0})
    sol = solver(x0=0.0, lbx=lbw, ubx=ubw, lbg=0.0, ubg=0.0)
    st = solver.stats()
    z = sol["x"].full().ravel()
    thetas = [z[k * 5 + 1] for k in range(N + 1)]
    print(f"status {st['return_status']} iterations {st['iter_count']} objective {float(sol['f']):.10f}")
    print(f"theta_N {thetas[-1]:.6f} max|u| {max(abs(z[k * 5 + 4]) for k in range(N)):.4f}")


if __name__ == "__main__":
    main()

"""IPOPT reference: the same OCP as the generated kernels, as one CasADi ``nlpsol('ipopt')`` NLP.

Multiple shooting with decision variables ``w = [X (nx x N+1), U (nu x N), S (slacks)]`` and NLP
parameters ``[x0; P]`` (P = np x N+1 stage parameters, column k is stage k)::

    min   sum_k l(X_k, U_k, P_k) + l_N(X_N, P_N) + sum_slacks (l1 s + 0.5 l2 s^2)
    s.t.  X_0 = x0,  X_{k+1} = F(X_k, U_k, P_k)
          lb <= h_i(X_k, U_k, P_k) <= ub         hard row i on each of its stages
          h_i + s_lo >= lb,  h_i - s_up <= ub    soft row i: one slack per finite side, s >= 0
          simple state / input bounds on their stages (variable bounds)

F, l, l_N, h, h_N are built from the same :class:`~codegen.ocp.Ocp` expressions as the kernels.

Settings (fixed, from the benchmark issue): exact Hessian, MUMPS, ``tol``, ``dual_inf_tol``,
``constr_viol_tol``, ``compl_inf_tol`` all 1e-6, ``max_iter`` 100, no JIT. Warm solves add
``warm_start_init_point=yes``, ``mu_init=1e-3`` and every ``warm_start_*_push``/``*_frac`` 1e-6.
Only the solver call is timed (``time.perf_counter``); IPOPT's own ``t_wall_total`` is reported too.
"""

from __future__ import annotations

import json
import math
import time
from typing import Dict, List, Optional, Sequence

import casadi as ca
import numpy as np

from .ocp import Ocp
from .reference_io import InputError, read_json_object

TOL = 1e-6
MAX_ITER = 100
BASE_OPTIONS = {
    "ipopt.hessian_approximation": "exact",
    "ipopt.linear_solver": "mumps",
    "ipopt.tol": TOL,
    "ipopt.dual_inf_tol": TOL,
    "ipopt.constr_viol_tol": TOL,
    "ipopt.compl_inf_tol": TOL,
    "ipopt.max_iter": MAX_ITER,
    "ipopt.print_level": 0,
    "ipopt.sb": "yes",
    "print_time": False,
    "record_time": True,
    "jit": False,
}
WARM_OPTIONS = {
    "ipopt.warm_start_init_point": "yes",
    "ipopt.mu_init": 1e-3,
    "ipopt.warm_start_bound_push": 1e-6,
    "ipopt.warm_start_bound_frac": 1e-6,
    "ipopt.warm_start_mult_bound_push": 1e-6,
    "ipopt.warm_start_slack_bound_push": 1e-6,
    "ipopt.warm_start_slack_bound_frac": 1e-6,
}




class IpoptOcp:
    """The NLP of one :class:`Ocp` with a cold and a warm-start IPOPT instance (built once)."""

    def __init__(self, ocp: Ocp) -> None:
        ocp.validate()
        self.ocp = ocp
        n, nx, nu, npar = ocp.horizon, ocp.nx, ocp.nu, ocp.np
        self.n, self.nx, self.nu, self.npar = n, nx, nu, npar
        x, u, p = ocp.x, ocp.u, ocp.p
        F = ca.Function("F", [x, u, p], [ocp.discrete_dynamics()])
        l = ca.Function("l", [x, u, p], [ocp.cost(False)])
        l_e = ca.Function("l_e", [x, p], [ocp.cost(True)])
        stage_rows, term_rows = ocp.stage_rows(), ocp.terminal_rows()
        h = ca.Function("h", [x, u, p], [ca.vertcat(*[c.expr for c in stage_rows]) if stage_rows
                                         else ca.SX(0, 1)])
        h_e = ca.Function("h_e", [x, p], [ca.vertcat(*[c.expr for c in term_rows]) if term_rows
                                          else ca.SX(0, 1)])

        X = ca.SX.sym("X", nx, n + 1)
        U = ca.SX.sym("U", nu, n)
        x0 = ca.SX.sym("x0", nx)
        P = ca.SX.sym("P", npar, n + 1)

        # Constraint rows: (stage, row expression, soft penalty, lb, ub); slacks added below.
        rows = []
        hk_cache: Dict[int, ca.SX] = {}
        for k in range(n + 1):
            if k < n:
                active = [(i, c) for i, c in enumerate(stage_rows) if c.first_stage <= k <= c.last_stage]
                if active:
                    hk_cache[k] = h(X[:, k], U[:, k], P[:, k])
                    rows += [(k, hk_cache[k][i], c) for i, c in active]
            else:
                if term_rows:
                    he = h_e(X[:, n], P[:, n])
                    rows += [(n, he[i], c) for i, c in enumerate(term_rows)]

        slack_specs = []  # (row index in `rows`, side, l1, l2)
        for r_idx, (_, _, c) in enumerate(rows):
            if c.soft is not None:
                for side, val in (("lo", c.lb), ("up", c.ub)):
                    if math.isfinite(val):
                        slack_specs.append((r_idx, side, float(c.soft.l1), float(c.soft.l2)))
        ns = len(slack_specs)
        S = ca.SX.sym("S", ns)
        self.ns = ns
        slack_of = {(r, side): j for j, (r, side, _, _) in enumerate(slack_specs)}

        g, lbg, ubg = [X[:, 0] - x0], [0.0] * nx, [0.0] * nx
        for k in range(n):
            g.append(X[:, k + 1] - F(X[:, k], U[:, k], P[:, k]))
            lbg += [0.0] * nx
            ubg += [0.0] * nx
        self.row_meta = []  # (stage, name, kind) for reports
        for r_idx, (k, expr, c) in enumerate(rows):
            if c.soft is None:
                g.append(expr)
                lbg.append(c.lb)
                ubg.append(c.ub)
                self.row_meta.append((k, c.name, "hard"))
            else:
                for side in ("lo", "up"):
                    j = slack_of.get((r_idx, side))
                    if j is None:
                        continue
                    if side == "lo":
                        g.append(expr + S[j])
                        lbg.append(c.lb)
                        ubg.append(math.inf)
                    else:
                        g.append(expr - S[j])
                        lbg.append(-math.inf)
                        ubg.append(c.ub)
                    self.row_meta.append((k, c.name, f"soft_{side}"))

        J = 0
        for k in range(n):
            J += l(X[:, k], U[:, k], P[:, k])
        J += l_e(X[:, n], P[:, n])
        for j, (_, _, l1, l2) in enumerate(slack_specs):
            J += l1 * S[j] + 0.5 * l2 * S[j] ** 2

        w = ca.vertcat(ca.vec(X), ca.vec(U), S)
        self.nw = w.shape[0]
        lbw = np.full(self.nw, -np.inf)
        ubw = np.full(self.nw, np.inf)
        for b in ocp.bounds:
            for k in range(b.first_stage, b.last_stage + 1):
                idx = (k * nx + b.index) if b.kind == "state" else (nx * (n + 1) + k * nu + b.index)
                lbw[idx], ubw[idx] = b.lb, b.ub
        lbw[self.nw - ns:] = 0.0
        self.lbw, self.ubw = lbw, ubw
        self.lbg, self.ubg = np.array(lbg, dtype=float), np.array(ubg, dtype=float)
        self.ng = len(lbg)

        nlp = {"x": w, "p": ca.vertcat(x0, ca.vec(P)), "f": J, "g": ca.vertcat(*g)}
        self.solver_cold = ca.nlpsol("ra_ipopt_cold", "ipopt", nlp, dict(BASE_OPTIONS))
        self.solver_warm = ca.nlpsol("ra_ipopt_warm", "ipopt", nlp, {**BASE_OPTIONS, **WARM_OPTIONS})
        # Slack initialisation: the violation of each soft row at the initial guess.
        viol = [rows[r][2].lb - rows[r][1] if side == "lo" else rows[r][1] - rows[r][2].ub
                for r, side, _, _ in slack_specs]
        self._slack_init = ca.Function("slack_init", [w, nlp["p"]],
                                       [ca.vertcat(*viol) if ns else ca.SX(0, 1)])

    # ---- helpers ------------------------------------------------------------------------

    def pack(self, xs: np.ndarray, us: np.ndarray, x0, params) -> (np.ndarray, np.ndarray):
        """Initial guess vector (slacks set to the guess's soft-row violations) and NLP params."""
        pvec = np.concatenate([np.asarray(x0, float), np.asarray(params, float).reshape(-1)])
        w0 = np.concatenate([xs.reshape(-1), us.reshape(-1), np.zeros(self.ns)])
        if self.ns:
            w0[self.nw - self.ns:] = np.maximum(0.0, np.array(self._slack_init(w0, pvec)).ravel())
        return w0, pvec

    def unpack(self, w: np.ndarray):
        n, nx, nu = self.n, self.nx, self.nu
        xs = w[: nx * (n + 1)].reshape(n + 1, nx)
        us = w[nx * (n + 1): nx * (n + 1) + nu * n].reshape(n, nu)
        return xs, us, w[self.nw - self.ns:]

    def solve(self, x0, params, x_init=None, u_init=None, warm: Optional[dict] = None) -> dict:
        """One solve. ``params`` is (N+1) x np; ``x_init`` (N+1) x nx, ``u_init`` N x nu
        (default: x0 repeated, zero input). ``warm`` = {"lam_g0", "lam_x0"} uses the warm solver."""
        n, nx, nu = self.n, self.nx, self.nu
        xs = np.tile(np.asarray(x0, float), (n + 1, 1)) if x_init is None else np.asarray(x_init, float)
        us = np.zeros((n, nu)) if u_init is None else np.asarray(u_init, float)
        w0, pvec = self.pack(xs, us, x0, params)
        args = dict(x0=w0, p=pvec, lbx=self.lbw, ubx=self.ubw, lbg=self.lbg, ubg=self.ubg)
        solver = self.solver_cold
        if warm is not None:
            solver = self.solver_warm
            args["lam_g0"] = warm["lam_g0"]
            args["lam_x0"] = warm["lam_x0"]
        t0 = time.perf_counter()
        sol = solver(**args)
        solve_ms = (time.perf_counter() - t0) * 1e3
        st = solver.stats()
        w = np.array(sol["x"]).ravel()
        xs_o, us_o, s_o = self.unpack(w)
        return {
            "status": st.get("return_status", "unknown"),
            "success": bool(st.get("success", False)),
            "iterations": int(st.get("iter_count", -1)),
            "objective": float(sol["f"]),
            "solve_ms": solve_ms,
            "ipopt_wall_ms": float(st.get("t_wall_total", float("nan"))) * 1e3,
            "max_slack": float(s_o.max()) if self.ns else 0.0,
            "x": xs_o.tolist(),
            "u": us_o.tolist(),
            "_lam_g": np.array(sol["lam_g"]).ravel(),
            "_lam_x": np.array(sol["lam_x"]).ravel(),
        }


def shift_trajectory(traj: np.ndarray, step: float, tau: float) -> np.ndarray:
    """Values at times ``step + k tau`` by linear interpolation of ``traj`` (row k at ``k tau``);
    times past the end repeat the last row."""
    traj = np.asarray(traj, float)
    t_old = np.arange(traj.shape[0]) * tau
    t_new = step + t_old
    return np.column_stack([np.interp(t_new, t_old, traj[:, j]) for j in range(traj.shape[1])]) \
        if traj.shape[1] else traj.copy()


# ---- JSON I/O ---------------------------------------------------------------------------

def _matrix(value, rows: int, cols: int, where: str) -> np.ndarray:
    if not isinstance(value, list) or len(value) != rows:
        got = len(value) if isinstance(value, list) else type(value).__name__
        raise InputError(f"{where}: expected a list of {rows} rows, got {got}")
    out = np.empty((rows, cols))
    for i, row in enumerate(value):
        if not isinstance(row, list) or len(row) != cols:
            got = len(row) if isinstance(row, list) else type(row).__name__
            raise InputError(f"{where}[{i}]: expected {cols} numbers, got {got}")
        try:
            out[i] = [float(v) for v in row]
        except (TypeError, ValueError):
            raise InputError(f"{where}[{i}]: not all numbers") from None
        if not np.all(np.isfinite(out[i])):
            raise InputError(f"{where}[{i}]: non-finite value")
    return out


def read_input(path: str, prob: IpoptOcp, replay: bool):
    """Parse ``in.json``; returns (snapshots [(x0, params)], control_period, init or None)."""
    data = read_json_object(path)
    if "snapshots" in data:
        snaps = data["snapshots"]
        if not isinstance(snaps, list) or not snaps:
            raise InputError(f"{path}: `snapshots` must be a non-empty list")
        if not replay and len(snaps) != 1:
            raise InputError(f"{path}: ipopt-solve takes exactly one snapshot, got {len(snaps)}")
    elif not replay and "x0" in data:
        snaps = [data]
    else:
        raise InputError(f"{path}: missing `snapshots`" + ("" if replay else " (or a top-level `x0`)"))
    n, nx, nu, npar = prob.n, prob.nx, prob.nu, prob.npar
    defaults = prob.ocp.parameter_defaults()
    parsed = []
    for i, s in enumerate(snaps):
        where = f"{path}: snapshots[{i}]"
        if not isinstance(s, dict) or "x0" not in s:
            raise InputError(f"{where}: must be an object with `x0`")
        x0 = _matrix([s["x0"]], 1, nx, f"{where}.x0")[0]
        params = _matrix(s["params"], n + 1, npar, f"{where}.params") if "params" in s else \
            np.tile(np.asarray(defaults, float), (n + 1, 1))
        parsed.append((x0, params))
    period = data.get("control_period", 0.2)
    if not isinstance(period, (int, float)) or not math.isfinite(period) or period < 0:
        raise InputError(f"{path}: control_period must be a finite number >= 0")
    init = data.get("init")
    if init is not None:
        if not isinstance(init, dict) or "x" not in init or "u" not in init:
            raise InputError(f"{path}: init must be an object with `x` and `u`")
        init = (_matrix(init["x"], n + 1, nx, f"{path}: init.x"), _matrix(init["u"], n, nu, f"{path}: init.u"))
    return parsed, float(period), init


def replay_snapshots(prob: IpoptOcp, snapshots, control_period: float, init=None) -> List[dict]:
    """Solve the snapshots in order; the first cold from ``init`` (default: x0 held, zero input),
    every later one warm-started from the previous solution shifted by ``control_period``."""
    results = []
    prev = None
    for x0, params in snapshots:
        if prev is None:
            x_init, u_init = (None, None) if init is None else init
            res = prob.solve(x0, params, x_init, u_init)
        else:
            xs = shift_trajectory(np.array(prev["x"]), control_period, prob.ocp.tau)
            us = shift_trajectory(np.array(prev["u"]), control_period, prob.ocp.tau)
            xs[0] = x0
            res = prob.solve(x0, params, xs, us, warm={"lam_g0": prev["_lam_g"], "lam_x0": prev["_lam_x"]})
        results.append(res)
        prev = res
    return results


def public(res: dict) -> dict:
    """A result without the internal multiplier arrays."""
    return {k: v for k, v in res.items() if not k.startswith("_")}


def run_cli(model, input_path: str, output_path: str, replay: bool) -> None:
    prob = IpoptOcp(model.ocp)
    snaps, period, init = read_input(input_path, prob, replay)
    results = replay_snapshots(prob, snaps, period, init)
    out = {"model": model.name, "solver": "ipopt", "casadi_version": ca.__version__,
           "settings": {k: v for k, v in {**BASE_OPTIONS, **WARM_OPTIONS}.items()},
           "snapshots": [public(r) for r in results]}
    with open(output_path, "w") as fh:
        json.dump(out, fh)
        fh.write("\n")
    ok = sum(r["success"] for r in results)
    ms = sorted(r["solve_ms"] for r in results)
    print(f"{model.name}: {len(results)} solve(s), {ok} converged, median {ms[len(ms) // 2]:.1f} ms, "
          f"first objective {results[0]['objective']:.6g}")


__all__ = ["IpoptOcp", "replay_snapshots", "shift_trajectory", "read_input", "InputError",
           "BASE_OPTIONS", "WARM_OPTIONS"]

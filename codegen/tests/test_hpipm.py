"""The HPIPM reference solves the QP it is given: objective against a dense solve, input errors."""

import copy
import os
import sys
import unittest

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import helpers  # noqa: E402,F401  (puts the repository on sys.path)

import casadi as ca  # noqa: E402

from codegen import hpipm  # noqa: E402

SETTINGS = {"tol_stat": 1e-10, "tol_eq": 1e-10, "tol_ineq": 1e-10, "tol_comp": 1e-10, "max_iter": 50}


def random_qp(seed: int, n: int = 6, nx: int = 3, nu: int = 2) -> dict:
    """A convex OCP-structured QP that uses every term of the mapping: x0 != 0, dynamics
    offsets, cross terms S, a soft row with an infinite side, a hard row, one-sided and
    two-sided boxes, and constraints that are active at the solution."""
    rng = np.random.default_rng(seed)
    stages = []
    for k in range(n + 1):
        term = k == n
        nuk = 0 if term else nu
        nz = nx + nuk
        m = rng.normal(size=(nz, nz))
        h = m @ m.T + 0.5 * np.eye(nz)
        ng = 2
        c = rng.normal(size=(ng, nx))
        d = rng.normal(size=(ng, nuk))
        st = {
            "nu": nuk, "ng": ng,
            "h": h.ravel(order="F").tolist(),
            "g": (3.0 * rng.normal(size=nz)).tolist(),
            "a": [] if term else (np.eye(nx) + 0.1 * rng.normal(size=(nx, nx))).ravel(order="F").tolist(),
            "b": [] if term else (0.3 * rng.normal(size=(nx, nuk))).ravel(order="F").tolist(),
            "bvec": [] if term else (0.05 * rng.normal(size=nx)).tolist(),
            "c": c.ravel(order="F").tolist(), "d": d.ravel(order="F").tolist(),
            # row 0 soft with only a lower side, row 1 hard and two-sided
            "lg": [-0.2, -0.5], "ug": [None, 0.5],
            "lbx": [None, -0.3, -0.4], "ubx": [None, 0.3, None],
            "lbu": [-0.5] * nuk, "ubu": [0.5] * nuk,
            "soft": [[2.0, 5.0], None],
        }
        stages.append(st)
    return {"nx": nx, "x0": [0.4, -0.2, 0.1], "stages": stages}


def dense_objective(qp: dict) -> float:
    """The same QP in CasADi's dense form, solved by IPOPT to 1e-12."""
    nx, st = qp["nx"], qp["stages"]
    n = len(st) - 1
    inf = lambda v, s: s * ca.inf if v is None else v  # noqa: E731
    xs = [ca.MX.sym(f"x{k}", nx) for k in range(n + 1)]
    w, lbw, ubw, g, lbg, ubg, f = [], [], [], [], [], [], 0
    for k, s in enumerate(st):
        nu = s["nu"]
        u = ca.MX.sym(f"u{k}", nu)
        z = ca.vertcat(xs[k], u)
        nz = nx + nu
        f += 0.5 * ca.mtimes([z.T, np.array(s["h"]).reshape((nz, nz), order="F"), z]) + ca.dot(np.array(s["g"]), z)
        w += [xs[k], u]
        lbw += (qp["x0"] if k == 0 else [inf(v, -1) for v in s["lbx"]]) + [inf(v, -1) for v in s["lbu"]]
        ubw += (qp["x0"] if k == 0 else [inf(v, 1) for v in s["ubx"]]) + [inf(v, 1) for v in s["ubu"]]
        if k < n:
            a = np.array(s["a"]).reshape((nx, nx), order="F")
            b = np.array(s["b"]).reshape((nx, nu), order="F")
            g.append(xs[k + 1] - (ca.mtimes(a, xs[k]) + ca.mtimes(b, u) + np.array(s["bvec"])))
            lbg += [0.0] * nx
            ubg += [0.0] * nx
        ng = s["ng"]
        cd = np.hstack([np.array(s["c"]).reshape((ng, nx), order="F"), np.array(s["d"]).reshape((ng, nu), order="F")])
        rows = ca.mtimes(cd, z)
        for j in range(ng):
            lo, hi = inf(s["lg"][j], -1), inf(s["ug"][j], 1)
            if s["soft"][j] is None:
                g.append(rows[j])
                lbg.append(lo)
                ubg.append(hi)
                continue
            l1, l2 = s["soft"][j]
            for side, bound in (("l", s["lg"][j]), ("u", s["ug"][j])):
                if bound is None:
                    continue
                sl = ca.MX.sym(f"s{side}{k}_{j}")
                w.append(sl)
                lbw.append(0.0)
                ubw.append(ca.inf)
                f += l1 * sl + 0.5 * l2 * sl ** 2
                g.append(rows[j] + sl if side == "l" else rows[j] - sl)
                lbg.append(bound if side == "l" else -ca.inf)
                ubg.append(ca.inf if side == "l" else bound)
    nlp = {"x": ca.vertcat(*w), "f": f, "g": ca.vertcat(*g)}
    solver = ca.nlpsol("dense", "ipopt", nlp, {"ipopt.print_level": 0, "ipopt.sb": "yes", "print_time": False, "ipopt.tol": 1e-12,
                                                    # no bound relaxation: IPOPT relaxes bounds by 1e-8 by default
                                                    "ipopt.bound_relax_factor": 0.0})
    res = solver(lbx=lbw, ubx=ubw, lbg=lbg, ubg=ubg)
    assert solver.stats()["success"], solver.stats()["return_status"]
    return float(res["f"])


class HpipmReference(unittest.TestCase):
    def test_objective_matches_a_dense_solve(self):
        qps = [random_qp(seed) for seed in (1, 2, 3)]
        out = hpipm.run({"settings": SETTINGS, "repeats": 2, "modes": ["SPEED", "BALANCE"], "qps": qps})
        self.assertIn(out["blasfeo_target"], {"GENERIC", "X64_INTEL_HASWELL", "X64_INTEL_SANDY_BRIDGE",
                                              "X64_INTEL_CORE", "X64_AMD_BULLDOZER", "ARMV8A_ARM_CORTEX_A57",
                                              "ARMV8A_ARM_CORTEX_A53", "ARMV7A_ARM_CORTEX_A15", "unknown"})
        for i, qp in enumerate(qps):
            ref = dense_objective(qp)
            for mode in ("SPEED", "BALANCE"):
                row = out["modes"][mode][i]
                self.assertEqual(row["status"], "SUCCESS", (mode, i, row))
                self.assertGreater(row["iterations"], 0)
                self.assertGreater(row["solve_us"], 0.0)
                self.assertLess(abs(row["objective"] - ref) / max(1.0, abs(ref)), 1e-9, (mode, i, row["objective"], ref))

    def test_active_soft_row_is_priced(self):
        # Without the soft row's penalty in HPIPM's cost the objective would drop: tighten the
        # soft row until it must be violated and check the penalty is paid as in the dense form.
        qp = random_qp(4)
        for st in qp["stages"]:
            st["lg"][0] = 5.0
        out = hpipm.run({"settings": SETTINGS, "qps": [qp]})
        row = out["modes"]["SPEED"][0]
        self.assertEqual(row["status"], "SUCCESS")
        ref = dense_objective(qp)
        self.assertLess(abs(row["objective"] - ref) / max(1.0, abs(ref)), 1e-9, (row["objective"], ref))

    def test_bad_input_names_the_key(self):
        qp = random_qp(5)
        bad = copy.deepcopy(qp)
        bad["stages"][2]["hessian"] = bad["stages"][2].pop("h")
        with self.assertRaises(hpipm.InputError) as err:
            hpipm.run({"settings": SETTINGS, "qps": [bad]})
        self.assertIn("qps[0].stages[2]", str(err.exception))
        with self.assertRaises(hpipm.InputError) as err:
            hpipm.run({"settings": SETTINGS, "qps": [qp], "modes": ["FAST"]})
        self.assertIn("FAST", str(err.exception))
        with self.assertRaises(hpipm.InputError) as err:
            hpipm.run({"settings": SETTINGS, "qps": [qp], "repeat": 3})
        self.assertIn("repeat", str(err.exception))
        short = copy.deepcopy(qp)
        short["stages"][1]["g"] = short["stages"][1]["g"][:-1]
        with self.assertRaises(hpipm.InputError) as err:
            hpipm.run({"settings": SETTINGS, "qps": [short]})
        self.assertIn("qps[0].stages[1].g", str(err.exception))


if __name__ == "__main__":
    unittest.main()

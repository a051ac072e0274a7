"""The weighted least-squares terms: cost value, time-step scaling and the Gauss-Newton residual."""

import os
import sys
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import helpers  # noqa: E402,F401  (puts the repository on sys.path)

import casadi as ca  # noqa: E402
import numpy as np  # noqa: E402

from codegen import Ocp, Rk4  # noqa: E402

W = [[10.0, 2.0, 0.0], [2.0, 1.0, 0.0], [0.0, 0.0, 0.1]]


def point_mass(tau=0.1):
    ocp = Ocp(horizon=5, tau=tau)
    p, v = ocp.state("p"), ocp.state("v")
    a = ocp.input("a")
    target = ocp.parameter("target", default=1.0)
    ocp.set_dynamics([v, a], Rk4())
    return ocp, p, v, a, target


def stage_cost(ocp):
    ocp.validate()
    return ca.Function("l", [ocp.x, ocp.u, ocp.p], [ocp.cost(False)])


class LeastSquares(unittest.TestCase):
    def setUp(self):
        self.x, self.u, self.par = np.array([0.3, -0.7]), np.array([0.4]), np.array([2.0])
        self.e = np.array([0.3 - 2.0, -0.7, 0.4])
        self.quad = 0.5 * self.e @ np.array(W) @ self.e

    def test_full_matrix_scaled_by_tau(self):
        for tau in (0.1, 0.5):
            ocp, p, v, a, target = point_mass(tau)
            ocp.add_stage_least_squares([p, v, a], ref=[target, 0, 0], W=W, scale_by_tau=True)
            got = float(stage_cost(ocp)(self.x, self.u, self.par))
            self.assertAlmostEqual(got, tau * self.quad, places=12)
            self.assertTrue(ocp.has_gauss_newton())

    def test_unscaled_matches_the_sqrt_residual_it_replaces(self):
        ocp, p, v, a, target = point_mass()
        ocp.add_stage_least_squares([p, v, a], ref=[target, 0, 0], W=W, scale_by_tau=False)
        got = float(stage_cost(ocp)(self.x, self.u, self.par))
        self.assertAlmostEqual(got, self.quad, places=12)
        # The hand-made equivalent: r = sqrt(W) e, with the matrix square root.
        ocp2, p, v, a, target = point_mass()
        lam, vec = np.linalg.eigh(np.array(W))
        root = vec @ np.diag(np.sqrt(lam)) @ vec.T
        ocp2.add_stage_residual(ca.mtimes(ca.DM(root), ca.vertcat(p - target, v, a)))
        self.assertAlmostEqual(float(stage_cost(ocp2)(self.x, self.u, self.par)), got, places=12)

    def test_diagonal_scalar_and_parameter_weights(self):
        ocp, p, v, a, target = point_mass()
        w = ocp.parameter("w", default=3.0)
        ocp.add_stage_least_squares([p, a], ref=[target, 0], W=[w, 0.5], scale_by_tau=True)
        ocp.add_stage_least_squares(v, W=4.0, scale_by_tau=False, name="speed")
        got = float(stage_cost(ocp)(self.x, self.u, [2.0, 3.0]))
        want = 0.1 * 0.5 * (3.0 * (0.3 - 2.0) ** 2 + 0.5 * 0.4 ** 2) + 0.5 * 4.0 * 0.7 ** 2
        self.assertAlmostEqual(got, want, places=12)

    def test_semidefinite_weight_and_terminal_term(self):
        ocp, p, v, a, target = point_mass()
        ocp.add_terminal_least_squares([p, v], ref=[target, 0], W=[[1.0, 1.0], [1.0, 1.0]])
        ocp.validate()
        l_e = ca.Function("le", [ocp.x, ocp.p], [ocp.cost(True)])
        self.assertAlmostEqual(float(l_e(self.x, self.par)), 0.5 * (0.3 - 2.0 - 0.7) ** 2, places=12)
        self.assertEqual(ocp.residual(True).shape[0], 1, "the zero eigenvalue adds no residual row")

    def test_hess_gn_is_tau_w_on_a_linear_output(self):
        from codegen import build_kernels
        ocp, p, v, a, target = point_mass(tau=0.2)
        ocp.add_stage_least_squares([p, v, a], ref=[target, 0, 0], W=W, scale_by_tau=True)
        ocp.add_terminal_least_squares([p, v], ref=[target, 0], W=[100, 10])
        gn = build_kernels(ocp, "pm")["hess_gn"]
        h = np.array(gn(self.x, self.u, self.par, 1.0))
        np.testing.assert_allclose(h, 0.2 * np.array(W), atol=1e-12)


if __name__ == "__main__":
    unittest.main()

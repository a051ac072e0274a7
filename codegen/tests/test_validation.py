"""Validation errors name the file and the line of the offending declaration."""

import os
import unittest

import os as _os, sys as _sys  # noqa: E401
_sys.path.insert(0, _os.path.dirname(_os.path.abspath(__file__)))
from helpers import line_of, run_cli, write_models

from codegen import ModelError, ModelLoadError, load_model

HEADER = """
from codegen import Ocp, Rk4, SoftPenalty

def build():
    ocp = Ocp(horizon=5, tau=0.1)
    p = ocp.state("p")
    v = ocp.state("v")
    a = ocp.input("a")
    w = ocp.parameter("w", 2, [1.0, 2.0])
    ocp.set_dynamics([v, a], Rk4())
    ocp.add_stage_residual([p, a])
"""

# (case name, body lines appended to build(), marker on the offending line, expected message part)
CASES = [
    ("lb_gt_ub", 'ocp.constraint("c", p * v, lb=2, ub=1)  # HERE', "lb 2 > ub 1"),
    ("duplicate_state", 'q = ocp.state("v")  # HERE', "duplicate name `v`"),
    ("duplicate_constraint", 'ocp.constraint("c", p, lb=0)\n    ocp.constraint("c", v, lb=0)  # HERE',
     "duplicate constraint name `c`"),
    ("u_terminal", 'ocp.constraint("c", p + a, ub=1, first_stage=0, last_stage=5)  # HERE',
     "depends on the inputs"),
    ("unknown_state_bound", 'ocp.bound_state("q", -1, 1)  # HERE', "unknown state `q`"),
    ("dynamics_dims", None, "expected 2x1"),
    ("nan_default", 'ocp.parameter("k", 3, [1.0, float("nan"), 2.0])  # HERE', "default[1]"),
    ("inf_default", 'ocp.parameter("k", 1, float("inf"))  # HERE', "not finite"),
    ("default_size", 'ocp.parameter("k", 3, [1.0, 2.0])  # HERE', "default has 2 values, size is 3"),
    ("bad_stage_range", 'ocp.constraint("c", p, lb=0, first_stage=3, last_stage=2)  # HERE',
     "bad stage range 3..2"),
    ("stage_past_horizon", 'ocp.bound_input("a", -1, 1, first_stage=0, last_stage=5)  # HERE',
     "bad stage range 0..5"),
    ("free_symbol", 'import casadi as ca\n    ocp.add_stage_cost(ca.SX.sym("zz") * p)  # HERE',
     "not states, inputs or parameters of this OCP: zz"),
    ("terminal_residual_u", 'ocp.add_terminal_residual([p, a])  # HERE', "depends on the inputs"),
    ("vector_constraint", 'ocp.constraint("c", w, lb=0)  # HERE', "must be scalar"),
    ("soft_zero", 'ocp.constraint("c", p, lb=0, soft=SoftPenalty(0, 0))  # HERE', "soft penalties"),
    ("reserved_name", 'ocp.parameter("type")  # HERE', "reserved word"),
    ("overlapping_bounds", 'ocp.bound_state("p", 0, 1)\n    ocp.bound_state("p", 0, 2, 3, 5)  # HERE',
     "overlap"),
    ("nan_in_cost", 'ocp.add_stage_cost(float("nan") * v ** 2, name="drag")  # HERE',
     "stage cost term `drag` contains the non-finite constant nan"),
    ("inf_in_constraint", 'ocp.constraint("c", p - float("inf") * v, ub=1)  # HERE',
     "constraint `c` contains the non-finite constant inf"),
    ("nan_in_terminal_residual", 'ocp.add_terminal_residual([p, v * float("nan")])  # HERE',
     "terminal residual `residual` row 1 contains the non-finite constant nan"),
    ("lsq_no_scaling", 'ocp.add_stage_least_squares([p, a], [1, 0], [[1, 0], [0, 1]])  # HERE',
     "pass scale_by_tau=True"),
    ("lsq_not_psd", 'ocp.add_stage_least_squares([p, a], 0, [[1, 2], [2, 1]], scale_by_tau=False)  # HERE',
     "not positive semi-definite"),
    ("lsq_not_symmetric", 'ocp.add_stage_least_squares([p, a], 0, [[1, 0.5], [0, 1]], scale_by_tau=False)  # HERE',
     "not symmetric"),
    ("lsq_nan_weight", 'ocp.add_stage_least_squares([p, a], 0, [1, float("nan")], scale_by_tau=True)  # HERE',
     "W[1] contains the non-finite value nan"),
    ("lsq_shape", 'ocp.add_stage_least_squares([p, a], [1, 2, 3], scale_by_tau=True)  # HERE',
     "ref has shape 3x1, y has 2 rows"),
    ("lsq_state_weight", 'ocp.add_stage_least_squares([p, a], 0, [v, 1], scale_by_tau=True)  # HERE',
     "W may depend on parameters only"),
]


def model_source(body):
    if body is None:  # dynamics with the wrong number of rows, declared in a fresh model
        return HEADER.replace("ocp.set_dynamics([v, a], Rk4())",
                              "ocp.set_dynamics([v, a, p], Rk4())  # HERE") + "    return ocp\n"
    return HEADER + "    " + body + "\n    return ocp\n"


class ValidationErrors(unittest.TestCase):
    def test_each_error_names_file_and_line(self):
        for name, body, message in CASES:
            with self.subTest(case=name):
                src = model_source(body)
                root = write_models({f"{name}.py": src})
                path = os.path.join(root, f"{name}.py")
                with self.assertRaises(ModelError) as ctx:
                    load_model(path).ocp.validate()
                text = str(ctx.exception)
                expected = f"{name}.py:{line_of(src, '# HERE')}: error:"
                self.assertIn(expected, text)
                self.assertIn(message, text)

    def test_cli_check_reports_and_fails(self):
        src = model_source(CASES[0][1])
        root = write_models({"m.py": src})
        res = run_cli("check", "--model", os.path.join(root, "m.py"))
        self.assertEqual(res.returncode, 2, res.stderr)
        first = res.stderr.splitlines()[0]
        self.assertRegex(first, r"m\.py:%d: error: constraint `c`: lb 2 > ub 1" % line_of(src, "# HERE"))

    def test_valid_model_passes(self):
        root = write_models({"ok.py": HEADER + "    return ocp\n"})
        res = run_cli("check", "--model", os.path.join(root, "ok.py"))
        self.assertEqual(res.returncode, 0, res.stderr)
        self.assertIn("ok: ok", res.stdout)

    def test_error_in_helper_points_at_helper_and_model(self):
        helper = """
        def add_rows(ocp, p):
            ocp.constraint("bad", p, lb=3, ub=1)  # HERE
        """
        model = HEADER.replace("from codegen import", "from common import rows\nfrom codegen import") \
            + "    rows.add_rows(ocp, p)  # CALL\n    return ocp\n"
        root = write_models({"common/__init__.py": "", "common/rows.py": helper, "m.py": model})
        with self.assertRaises(ModelError) as ctx:
            load_model(os.path.join(root, "m.py"))
        text = str(ctx.exception)
        self.assertIn(f"rows.py:{line_of(helper, '# HERE')}: error: constraint `bad`", text)
        self.assertIn(f"m.py:{line_of(model, '# CALL')}", text)


class PythonExceptions(unittest.TestCase):
    def test_name_error_first_line_and_traceback(self):
        src = HEADER + "    undefined_thing + 1  # HERE\n    return ocp\n"
        root = write_models({"m.py": src})
        res = run_cli("check", "--model", os.path.join(root, "m.py"))
        self.assertEqual(res.returncode, 1)
        lines = res.stderr.splitlines()
        self.assertRegex(lines[0], r"m\.py:%d: error: NameError: name 'undefined_thing'" % line_of(src, "# HERE"))
        self.assertIn("Traceback (most recent call last)", res.stderr)

    def test_exception_in_helper_names_deepest_frame(self):
        helper = "def f():\n    return 1 / 0  # HERE\n"
        model = "from common import h\n\ndef build():\n    return h.f()\n"
        root = write_models({"common/__init__.py": "", "common/h.py": helper, "m.py": model})
        with self.assertRaises(ModelLoadError) as ctx:
            load_model(os.path.join(root, "m.py"))
        self.assertRegex(ctx.exception.first_line, r"h\.py:2: error: ZeroDivisionError")

    def test_syntax_error(self):
        src = "def build(:\n    pass\n"
        root = write_models({"m.py": src})
        res = run_cli("check", "--model", os.path.join(root, "m.py"))
        self.assertEqual(res.returncode, 1)
        self.assertRegex(res.stderr.splitlines()[0], r"m\.py:1: error: SyntaxError")

    def test_missing_build_and_wrong_return(self):
        root = write_models({"a.py": "x = 1\n", "b.py": "def build():\n    return 42\n"})
        with self.assertRaises(ModelLoadError) as ctx:
            load_model(os.path.join(root, "a.py"))
        self.assertIn("no function `build()`", str(ctx.exception))
        with self.assertRaises(ModelLoadError) as ctx:
            load_model(os.path.join(root, "b.py"))
        self.assertIn("b.py:1: error: build() returned int", str(ctx.exception))

    def test_helper_is_not_a_model(self):
        root = write_models({"common/__init__.py": "", "common/h.py": "def build():\n    pass\n"})
        with self.assertRaises(ModelLoadError) as ctx:
            load_model(os.path.join(root, "common", "h.py"))
        self.assertIn("not a top-level model file", str(ctx.exception))


if __name__ == "__main__":
    unittest.main()

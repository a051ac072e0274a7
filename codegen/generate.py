"""Kernel construction and C/manifest emission (the format is specified in ``MANIFEST.md``).

Every kernel is an SX ``casadi.Function`` named ``<model>_<role>`` with dense outputs, written
to its own C file by its own ``CodeGenerator`` so that ``cc`` can compile them in parallel.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from collections import OrderedDict
from dataclasses import dataclass
from typing import Dict, List, Optional, Sequence, Tuple

import casadi as ca

from .ocp import Constraint, Ocp

SCHEMA_VERSION = 1
PACKAGE_DIR = os.path.dirname(os.path.abspath(__file__))

#: Options of every CodeGenerator: i64 indices, plain C, no driver, no MATLAB glue.
CODEGEN_OPTIONS = {"casadi_int": "long long int", "casadi_real": "double", "main": False,
                   "mex": False, "with_header": False, "cpp": False}


@dataclass
class Kernel:
    """One kernel before code generation."""

    role: str
    inputs: List[Tuple[str, ca.SX]]
    outputs: List[Tuple[str, ca.SX]]


def build_kernels(ocp: Ocp, name: str) -> Dict[str, ca.Function]:
    """All kernels of ``ocp`` as CasADi Functions keyed by role (calls ``ocp.validate()``).

    Outputs are densified; the structural nonzero count before densifying is kept in
    ``fn.structural_nnz`` (a list, one entry per output) for the manifest.
    """
    ocp.validate()
    x, u, p = ocp.x, ocp.u, ocp.p
    nx, nu = ocp.nx, ocp.nu
    z = ca.vertcat(x, u)
    F = ocp.discrete_dynamics()
    l = ocp.cost(False)
    l_e = ocp.cost(True)
    stage_rows = ocp.stage_rows()
    term_rows = ocp.terminal_rows()
    h = ca.vertcat(*[c.expr for c in stage_rows]) if stage_rows else ca.SX(0, 1)
    h_e = ca.vertcat(*[c.expr for c in term_rows]) if term_rows else ca.SX(0, 1)
    nh, nh_e = h.shape[0], h_e.shape[0]

    sigma = ca.SX.sym("sigma")
    lam = ca.SX.sym("lam", nx)
    mu = ca.SX.sym("mu", nh)
    mu_e = ca.SX.sym("mu", nh_e)

    # Exact Hessian of the Lagrangian sigma*l + lam^T F + mu^T h, w.r.t. z = [x; u].
    lagr = sigma * l + ca.dot(lam, F) + (ca.dot(mu, h) if nh else 0)
    hess = ca.hessian(lagr, z)[0]
    lagr_e = sigma * l_e + (ca.dot(mu_e, h_e) if nh_e else 0)
    hess_e = ca.hessian(lagr_e, x)[0]
    grad = ca.jacobian(l, z).T
    grad_e = ca.jacobian(l_e, x).T

    xup = [("x", x), ("u", u), ("p", p)]
    xp = [("x", x), ("p", p)]
    kernels = [
        Kernel("dyn", xup, [("x_next", F)]),
        Kernel("dyn_jac", xup, [("x_next", F), ("A", ca.jacobian(F, x)), ("B", ca.jacobian(F, u))]),
        Kernel("cost", xup, [("l", l)]),
        Kernel("cost_grad", xup, [("l", l), ("g", grad)]),
        Kernel("hess", xup + [("sigma", sigma), ("lam", lam), ("mu", mu)], [("H", hess)]),
        Kernel("con", xup, [("h", h)]),
        Kernel("con_jac", xup, [("h", h), ("C", ca.jacobian(h, x)), ("D", ca.jacobian(h, u))]),
        Kernel("cost_e", xp, [("l_N", l_e)]),
        Kernel("cost_grad_e", xp, [("l_N", l_e), ("g", grad_e)]),
        Kernel("hess_e", xp + [("sigma", sigma), ("mu", mu_e)], [("H", hess_e)]),
        Kernel("con_e", xp, [("h_N", h_e)]),
        Kernel("con_jac_e", xp, [("h_N", h_e), ("C", ca.jacobian(h_e, x))]),
    ]
    if ocp.has_gauss_newton():
        # sigma * (J_r^T J_r + Hess(l - 0.5 r^T r)): the residual part by Gauss-Newton, the
        # extra (e.g. Gaussian regulation) terms keep their exact Hessian.
        def gn(r, extra, w):
            jr = ca.jacobian(r, w)
            return sigma * (ca.mtimes(jr.T, jr) + ca.hessian(extra, w)[0])
        kernels.append(Kernel("hess_gn", xup + [("sigma", sigma)],
                              [("H", gn(ocp.residual(False), ocp.extra_cost(False), z))]))
        kernels.append(Kernel("hess_gn_e", xp + [("sigma", sigma)],
                              [("H", gn(ocp.residual(True), ocp.extra_cost(True), x))]))

    out: Dict[str, ca.Function] = OrderedDict()
    for k in kernels:
        # Empty column vectors keep a 0x1 shape (CasADi would make them 0x0 otherwise).
        exprs = [e if e.shape[0] else ca.SX(0, e.shape[1] or 1) for _, e in k.outputs]
        nnz = [int(e.nnz()) for e in exprs]
        fn = ca.Function(f"{name}_{k.role}", [s for _, s in k.inputs], [ca.densify(e) for e in exprs],
                         [n for n, _ in k.inputs], [n for n, _ in k.outputs])
        fn.structural_nnz = nnz  # type: ignore[attr-defined]
        out[k.role] = fn
    _ = nu
    return out


def emit_c(fn: ca.Function, out_dir: str) -> str:
    """Write ``fn`` alone into ``<out_dir>/<fn.name()>.c``; return the file name."""
    fname = f"{fn.name()}.c"
    cg = ca.CodeGenerator(fname, CODEGEN_OPTIONS)
    cg.add(fn)
    cg.generate(out_dir + os.sep)
    return fname


def _bound_json(v: float) -> Optional[float]:
    return None if math.isinf(v) else v


def _site(loc, models_root: Optional[str]) -> str:
    """``file:line`` of a declaration, relative to the models directory's parent when inside it
    (e.g. ``models/common/roboat.py:91``) so manifests do not depend on the working directory."""
    path = loc.file
    if models_root and os.path.abspath(path).startswith(os.path.abspath(models_root) + os.sep):
        path = os.path.relpath(path, os.path.dirname(os.path.abspath(models_root)))
    return f"{path}:{loc.line}"


def _constraint_json(c: Constraint, first: int, last: int, models_root: Optional[str]) -> dict:
    return {
        "name": c.name, "group": c.group, "lb": _bound_json(c.lb), "ub": _bound_json(c.ub),
        "first_stage": first, "last_stage": last,
        "soft": None if c.soft is None else {"l1": float(c.soft.l1), "l2": float(c.soft.l2)},
        "depends_on_u": c.depends_on_u, "declared_at": _site(c.location, models_root),
    }


#: The files of this package that ``python -m codegen generate`` reads, and the only ones that
#: enter the input hash: editing the tests, the READMEs or the IPOPT reference (``ipopt.py``)
#: regenerates nothing. ``solver_gen`` embeds exactly these files (``GENERATION_FILES`` in
#: ``solver_gen/src/package.rs``) and recomputes the hash over them; a Rust test checks that
#: both lists agree and a Python test that generation imports nothing else.
GENERATION_FILES = ("__init__.py", "__main__.py", "errors.py", "generate.py", "loader.py", "ocp.py")


def codegen_files() -> List[str]:
    """The package files generation reads (:data:`GENERATION_FILES`), sorted, as paths."""
    return sorted(os.path.join(PACKAGE_DIR, name) for name in GENERATION_FILES)


def input_hash(source_files: Sequence[str], models_root: Optional[str] = None) -> str:
    """sha256 over the model's source files, the generation files of codegen and the casadi version.

    Each file contributes ``<label>\\0<sha256 of contents>\\n`` where the label is its path
    relative to the models directory (model files) or to the codegen package, so the hash is
    the same in any checkout location and for the copy of the package ``solver_gen`` installs.
    """
    h = hashlib.sha256()
    h.update(f"casadi={ca.__version__}\n".encode())
    for f in sorted(source_files):
        label = os.path.relpath(f, models_root) if models_root else os.path.basename(f)
        with open(f, "rb") as fh:
            h.update(f"models/{label}\0{hashlib.sha256(fh.read()).hexdigest()}\n".encode())
    for f in codegen_files():
        with open(f, "rb") as fh:
            h.update(f"codegen/{os.path.relpath(f, PACKAGE_DIR)}\0"
                     f"{hashlib.sha256(fh.read()).hexdigest()}\n".encode())
    return h.hexdigest()


def manifest(ocp: Ocp, name: str, functions: Dict[str, ca.Function], files: Dict[str, str],
             model_file: str, source_files: Sequence[str], models_root: Optional[str]) -> dict:
    """The manifest dict (schema in ``MANIFEST.md``)."""
    n = ocp.horizon
    d = ocp.dynamics
    integ = {"method": "discrete", "substeps": 1} if d is None or d.integrator is None else \
        {"method": d.integrator.method, "substeps": d.integrator.substeps}
    stage_rows, term_rows = ocp.stage_rows(), ocp.terminal_rows()
    fjson = OrderedDict()
    for role, fn in functions.items():
        nnz = getattr(fn, "structural_nnz", [None] * fn.n_out())
        fjson[role] = {
            "c_name": fn.name(), "file": files[role],
            "sz_arg": int(fn.sz_arg()), "sz_res": int(fn.sz_res()),
            "sz_iw": int(fn.sz_iw()), "sz_w": int(fn.sz_w()),
            "inputs": [{"name": fn.name_in(i), "rows": int(fn.size1_in(i)), "cols": int(fn.size2_in(i))}
                       for i in range(fn.n_in())],
            "outputs": [{"name": fn.name_out(i), "rows": int(fn.size1_out(i)),
                         "cols": int(fn.size2_out(i)), "structural_nnz": nnz[i]}
                        for i in range(fn.n_out())],
        }

    def bound_json(b):
        return {"index": b.index, "name": b.name, "lb": _bound_json(b.lb), "ub": _bound_json(b.ub),
                "first_stage": b.first_stage, "last_stage": b.last_stage,
                "declared_at": _site(b.location, models_root)}

    nr = int(ocp.residual(False).shape[0])
    nr_e = int(ocp.residual(True).shape[0])
    options = OrderedDict(ocp.options)
    if ocp.description and "description" not in options:
        options["description"] = ocp.description
    return OrderedDict([
        ("schema_version", SCHEMA_VERSION),
        ("name", name),
        ("display_name", ocp.display_name or name),
        ("model_file", os.path.abspath(model_file)),
        ("source_files", [os.path.abspath(f) for f in source_files]),
        ("input_hash", input_hash(source_files, models_root)),
        ("casadi_version", ca.__version__),
        ("horizon", n),
        ("tau", ocp.tau),
        ("integrator", integ),
        ("dims", OrderedDict([("nx", ocp.nx), ("nu", ocp.nu), ("np", ocp.np),
                              ("nh", len(stage_rows)), ("nh_e", len(term_rows)),
                              ("nr", nr), ("nr_e", nr_e)])),
        ("states", [{"name": v.name, "description": v.description} for v in ocp.states]),
        ("controls", [{"name": v.name, "description": v.description} for v in ocp.inputs]),
        ("parameters", [{"name": q.name, "size": q.size, "offset": q.offset, "default": q.default,
                         "description": q.description} for q in ocp.parameters]),
        ("state_bounds", [bound_json(b) for b in ocp.bounds if b.kind == "state"]),
        ("input_bounds", [bound_json(b) for b in ocp.bounds if b.kind == "input"]),
        ("stage_constraints", [_constraint_json(c, c.first_stage, min(c.last_stage, n - 1), models_root)
                               for c in stage_rows]),
        ("terminal_constraints", [_constraint_json(c, n, n, models_root) for c in term_rows]),
        ("has_gauss_newton", ocp.has_gauss_newton()),
        ("functions", fjson),
        ("options", options),
    ])


def generate(ocp: Ocp, name: str, out_dir: str, model_file: str, source_files: Sequence[str],
             models_root: Optional[str] = None) -> dict:
    """Validate, write ``<out_dir>/<name>_<role>.c`` for every kernel and ``manifest.json``.

    The manifest is written last (atomically), so its presence means the C files are complete.
    Returns the manifest dict.
    """
    functions = build_kernels(ocp, name)
    os.makedirs(out_dir, exist_ok=True)
    files = {role: emit_c(fn, out_dir) for role, fn in functions.items()}
    m = manifest(ocp, name, functions, files, model_file, source_files, models_root)
    tmp = os.path.join(out_dir, "manifest.json.tmp")
    with open(tmp, "w") as fh:
        json.dump(m, fh, indent=2)
        fh.write("\n")
    os.replace(tmp, os.path.join(out_dir, "manifest.json"))
    return m

"""HPIPM reference for the QP solver: the same OCP-structured QPs, solved by HPIPM.

CasADi's wheel (pinned, see ``CASADI_VERSION``) ships ``libhpipm.so`` and ``libblasfeo.so``
next to its own library; this module calls HPIPM's C API on them directly (``ctypes``), so
the figure it measures is HPIPM's interior-point solve alone: only the
``d_ocp_qp_ipm_solve`` call is timed (``time.perf_counter_ns``), every structure is created
once per set of dimensions and the data is set before the clock starts.

The QP (our ``OcpQp``, stage k = 0..N with ``z_k = [x_k; u_k]``)::

    min  sum_k 0.5 z_k^T H_k z_k + g_k^T z_k + sum_soft (l1 s + 0.5 l2 s^2)
    s.t. x_{k+1} = A_k x_k + B_k u_k + b_k,  x_0 fixed
         lg <= C_k x_k + D_k u_k <= ug   (soft rows: one slack per side, s >= 0)
         lbx <= x_k <= ubx (k >= 1),  lbu <= u_k <= ubu

maps onto HPIPM's with ``x_0`` eliminated as our solver does (stage 0 has no state: its
``r``, ``b`` and row bounds absorb ``x_0``, the constant terms are added to the objective),
infinite bounds masked (``d_ocp_qp_set_*_mask``), soft rows as HPIPM slacks with
``Zl = Zu = l2``, ``zl = zu = l1`` and slack bounds 0.

Input (JSON; an infinite bound may be written as ``null``, as serde_json writes it)::

    {"settings": {"tol_stat", "tol_eq", "tol_ineq", "tol_comp", "max_iter"},
     "repeats": R, "modes": ["SPEED", ...],
     "qps": [{"nx", "x0", "stages": [{"nu", "ng", "h", "g", "a", "b", "bvec", "c", "d",
                                      "lg", "ug", "lbx", "ubx", "lbu", "ubu", "soft"}]}]}

Output: per mode and QP the status, iterations, median solve time over the R repeats [µs],
objective and HPIPM's residuals; the BLASFEO target (it decides the kernels).
"""

from __future__ import annotations

import ctypes as C
import json
import math
import os
import statistics
import time
from typing import Dict, List, Optional

import casadi as ca
import numpy as np

from .reference_io import InputError, read_json_object

# HPIPM's `enum hpipm_mode`.
MODES = {"SPEED_ABS": 0, "SPEED": 1, "BALANCE": 2, "ROBUST": 3}
# HPIPM's `enum hpipm_status`.
STATUS = {0: "SUCCESS", 1: "MAX_ITER", 2: "MIN_STEP", 3: "NAN_SOL", 4: "INCONS_EQ"}
# Classic Riccati recursion: like our solver's it needs only the reduced Hessians positive
# definite (the square-root form of the SPEED/BALANCE defaults needs every P_k to be).
RIC_ALG = 0




def library_dir() -> str:
    """The directory of CasADi's shared libraries (HPIPM and BLASFEO among them)."""
    return os.path.dirname(os.path.abspath(ca.__file__))


class Hpipm:
    """``libhpipm.so`` / ``libblasfeo.so`` of the CasADi wheel, with the signatures used here."""

    def __init__(self) -> None:
        d = library_dir()
        # BLASFEO first and global: libhpipm resolves its symbols from it
        self.blasfeo = C.CDLL(os.path.join(d, "libblasfeo.so"), mode=C.RTLD_GLOBAL)
        self.lib = C.CDLL(os.path.join(d, "libhpipm.so"))
        L = self.lib
        P, I, D = C.c_void_p, C.POINTER(C.c_int), C.POINTER(C.c_double)
        for name in ("d_ocp_qp_dim_strsize", "d_ocp_qp_strsize", "d_ocp_qp_sol_strsize",
                     "d_ocp_qp_ipm_arg_strsize", "d_ocp_qp_ipm_ws_strsize"):
            getattr(L, name).restype = C.c_size_t
            getattr(L, name).argtypes = []
        L.d_ocp_qp_dim_memsize.restype = C.c_size_t
        L.d_ocp_qp_dim_memsize.argtypes = [C.c_int]
        L.d_ocp_qp_dim_create.argtypes = [C.c_int, P, P]
        L.d_ocp_qp_dim_set_all.argtypes = [I, I, I, I, I, I, I, I, P]
        for name in ("d_ocp_qp_memsize", "d_ocp_qp_sol_memsize", "d_ocp_qp_ipm_arg_memsize"):
            getattr(L, name).restype = C.c_size_t
            getattr(L, name).argtypes = [P]
        L.d_ocp_qp_ipm_ws_memsize.restype = C.c_size_t
        L.d_ocp_qp_ipm_ws_memsize.argtypes = [P, P]
        L.d_ocp_qp_create.argtypes = [P, P, P]
        L.d_ocp_qp_sol_create.argtypes = [P, P, P]
        L.d_ocp_qp_ipm_arg_create.argtypes = [P, P, P]
        L.d_ocp_qp_ipm_ws_create.argtypes = [P, P, P, P]
        L.d_ocp_qp_ipm_arg_set_default.argtypes = [C.c_int, P]
        PP = C.POINTER(D)
        PI = C.POINTER(I)
        L.d_ocp_qp_set_all.argtypes = [PP, PP, PP, PP, PP, PP, PP, PP, PI, PP, PP, PI, PP, PP,
                                       PP, PP, PP, PP, PP, PP, PP, PP, PI, PP, PP, P]
        for side in ("lbx", "ubx", "lbu", "ubu", "lg", "ug"):
            f = getattr(L, f"d_ocp_qp_set_{side}_mask")
            f.argtypes = [C.c_int, D, P]
        for name in ("iter_max", "warm_start", "ric_alg"):
            getattr(L, f"d_ocp_qp_ipm_arg_set_{name}").argtypes = [I, P]
        for name in ("tol_stat", "tol_eq", "tol_ineq", "tol_comp"):
            getattr(L, f"d_ocp_qp_ipm_arg_set_{name}").argtypes = [D, P]
        L.d_ocp_qp_ipm_solve.argtypes = [P, P, P, P]
        L.d_ocp_qp_ipm_get_status.argtypes = [P, I]
        L.d_ocp_qp_ipm_get_iter.argtypes = [P, I]
        for name in ("max_res_stat", "max_res_eq", "max_res_ineq", "max_res_comp", "obj"):
            getattr(L, f"d_ocp_qp_ipm_get_{name}").argtypes = [P, D]

    @staticmethod
    def blasfeo_target() -> str:
        """The target BLASFEO was built for, from the ``blasfeo_target.h`` installed with it
        (``GENERIC``: portable C kernels, no AVX2/FMA)."""
        path = os.path.join(library_dir(), "include", "blasfeo_target.h")
        try:
            with open(path) as fh:
                for line in fh:
                    parts = line.split()
                    if len(parts) >= 2 and parts[0] == "#define" and parts[1].startswith("TARGET_") \
                            and not parts[1].startswith("TARGET_NEED"):
                        return parts[1][len("TARGET_"):]
        except OSError:
            pass
        return "unknown"


def _buffer(size: int):
    # HPIPM aligns inside the block it is given; the slack keeps the aligned part in range
    return C.create_string_buffer(int(size) + 64)


def _num(v, what: str) -> float:
    if v is None:
        return math.nan  # a null bound; the caller decides which infinity it is
    if not isinstance(v, (int, float)):
        raise InputError(f"{what}: expected a number, got {v!r}")
    return float(v)


def _vec(stage: dict, key: str, n: int, where: str, inf: Optional[float] = None) -> np.ndarray:
    """`stage[key]`, `n` numbers; `null` is `inf` where given (a bound), else an error."""
    if key not in stage:
        raise InputError(f"{where}: missing key '{key}'")
    vals = stage[key]
    if not isinstance(vals, list) or len(vals) != n:
        raise InputError(f"{where}.{key}: expected {n} numbers")
    out = np.array([_num(v, f"{where}.{key}") for v in vals], dtype=float)
    if inf is not None:
        out[np.isnan(out)] = inf
    elif np.isnan(out).any():
        raise InputError(f"{where}.{key}: null or NaN entry")
    return out


STAGE_KEYS = {"nu", "ng", "h", "g", "a", "b", "bvec", "c", "d", "lg", "ug", "lbx", "ubx", "lbu",
              "ubu", "soft"}


class HpipmQp:
    """HPIPM's dims, QP, solution, arguments and workspace for one shape of QP."""

    def __init__(self, hp: Hpipm, shape: List[tuple], nx: int, settings: dict, mode: str) -> None:
        L = self.L = hp.lib
        self.shape = shape  # per stage (nu, ng, soft row indices)
        n = len(shape) - 1
        self.n, self.nx = n, nx
        ia = lambda vals: (C.c_int * len(vals))(*vals)  # noqa: E731
        nxs = [0] + [nx] * n  # x_0 eliminated
        nus = [s[0] for s in shape]
        ngs = [s[1] for s in shape]
        nsg = [len(s[2]) for s in shape]
        zeros = [0] * (n + 1)
        self.dim_mem = _buffer(L.d_ocp_qp_dim_memsize(n))
        self.dim = _buffer(L.d_ocp_qp_dim_strsize())
        L.d_ocp_qp_dim_create(n, self.dim, self.dim_mem)
        # every state (from stage 1) and input is boxed, infinite sides masked: nbx = nx, nbu = nu
        self._ints = [ia(nxs), ia(nus), ia(nxs), ia(nus), ia(ngs), ia(zeros), ia(zeros), ia(nsg)]
        L.d_ocp_qp_dim_set_all(*self._ints, self.dim)
        self.qp = _buffer(L.d_ocp_qp_strsize())
        self.qp_mem = _buffer(L.d_ocp_qp_memsize(self.dim))
        L.d_ocp_qp_create(self.dim, self.qp, self.qp_mem)
        self.sol = _buffer(L.d_ocp_qp_sol_strsize())
        self.sol_mem = _buffer(L.d_ocp_qp_sol_memsize(self.dim))
        L.d_ocp_qp_sol_create(self.dim, self.sol, self.sol_mem)
        self.arg = _buffer(L.d_ocp_qp_ipm_arg_strsize())
        self.arg_mem = _buffer(L.d_ocp_qp_ipm_arg_memsize(self.dim))
        L.d_ocp_qp_ipm_arg_create(self.dim, self.arg, self.arg_mem)
        L.d_ocp_qp_ipm_arg_set_default(MODES[mode], self.arg)
        ci, cd = C.c_int, C.c_double
        L.d_ocp_qp_ipm_arg_set_iter_max(C.byref(ci(int(settings["max_iter"]))), self.arg)
        for name in ("tol_stat", "tol_eq", "tol_ineq", "tol_comp"):
            getattr(L, f"d_ocp_qp_ipm_arg_set_{name}")(C.byref(cd(float(settings[name]))), self.arg)
        L.d_ocp_qp_ipm_arg_set_warm_start(C.byref(ci(0)), self.arg)
        L.d_ocp_qp_ipm_arg_set_ric_alg(C.byref(ci(RIC_ALG)), self.arg)
        self.ws = _buffer(L.d_ocp_qp_ipm_ws_strsize())
        self.ws_mem = _buffer(L.d_ocp_qp_ipm_ws_memsize(self.dim, self.arg))
        L.d_ocp_qp_ipm_ws_create(self.dim, self.arg, self.ws, self.ws_mem)

    def set_data(self, qp: dict, i: int) -> float:
        """Writes `qp` (`qps[i]`) into HPIPM's QP; returns the objective's constant part (from
        `x_0`)."""
        nx, n = self.nx, self.n
        x0 = np.array([_num(v, f"qps[{i}].x0") for v in qp["x0"]], dtype=float)
        keep: list = []  # keeps every array alive until the solve

        def dp(arr: np.ndarray):
            a = np.ascontiguousarray(arr, dtype=float)
            keep.append(a)
            return a.ctypes.data_as(C.POINTER(C.c_double))

        def ip(vals: List[int]):
            a = (C.c_int * max(len(vals), 1))(*vals)
            keep.append(a)
            return C.cast(a, C.POINTER(C.c_int))

        fields = {k: [] for k in ("A", "B", "b", "Q", "S", "R", "q", "r", "idxbx", "lbx", "ubx",
                                  "idxbu", "lbu", "ubu", "C", "D", "lg", "ug", "Zl", "Zu", "zl",
                                  "zu", "idxs", "ls", "us")}
        masks = []
        const = 0.0
        for k, st in enumerate(qp["stages"]):
            where = f"qps[{i}].stages[{k}]"
            unknown = set(st) - STAGE_KEYS
            if unknown:
                raise InputError(f"{where}: unknown key(s) {sorted(unknown)}")
            nu, ng, soft_rows = self.shape[k]
            nz = nx + nu
            term = k == n
            nxd = 0 if term else nx
            H = _vec(st, "h", nz * nz, where).reshape((nz, nz), order="F")
            g = _vec(st, "g", nz, where)
            A = _vec(st, "a", nxd * nx, where).reshape((nxd, nx), order="F")
            B = _vec(st, "b", nxd * nu, where).reshape((nxd, nu), order="F")
            bv = _vec(st, "bvec", nxd, where)
            Cm = _vec(st, "c", ng * nx, where).reshape((ng, nx), order="F")
            Dm = _vec(st, "d", ng * nu, where).reshape((ng, nu), order="F")
            lg = _vec(st, "lg", ng, where, -math.inf)
            ug = _vec(st, "ug", ng, where, math.inf)
            lbx, ubx = _vec(st, "lbx", nx, where, -math.inf), _vec(st, "ubx", nx, where, math.inf)
            lbu, ubu = _vec(st, "lbu", nu, where, -math.inf), _vec(st, "ubu", nu, where, math.inf)
            Q, S, R = H[:nx, :nx], H[nx:, :nx], H[nx:, nx:]
            q, r = g[:nx], g[nx:]
            if k == 0:
                # x_0 is data: r += S x0, b += A x0, row bounds -= C x0, constants aside
                const = 0.5 * float(x0 @ Q @ x0) + float(q @ x0)
                r = r + S @ x0
                if not term:
                    bv = bv + A @ x0
                cx = Cm @ x0
                lg, ug = lg - cx, ug - cx
                Q, S, q, A, Cm = np.zeros((0, 0)), np.zeros((nu, 0)), np.zeros(0), np.zeros((nxd, 0)), np.zeros((ng, 0))
                lbx, ubx = np.zeros(0), np.zeros(0)
            soft = st["soft"]
            if not isinstance(soft, list) or len(soft) != ng:
                raise InputError(f"{where}.soft: expected {ng} entries")
            l1 = np.array([soft[j][0] for j in soft_rows], dtype=float)
            l2 = np.array([soft[j][1] for j in soft_rows], dtype=float)
            nbu, nbx = nu, (0 if k == 0 else nx)
            for key, val in (("A", A), ("B", B), ("b", bv), ("Q", Q), ("S", S), ("R", R),
                             ("q", q), ("r", r), ("C", Cm), ("D", Dm), ("Zl", l2), ("Zu", l2),
                             ("zl", l1), ("zu", l1), ("ls", np.zeros(len(soft_rows))),
                             ("us", np.zeros(len(soft_rows)))):
                fields[key].append(dp(val.ravel(order="F")))
            fields["idxbx"].append(ip(list(range(nbx))))
            fields["idxbu"].append(ip(list(range(nbu))))
            # [bu, bx, g] is HPIPM's order of the inequality constraints
            fields["idxs"].append(ip([nbu + nbx + j for j in soft_rows]))
            sides = []
            for key, val in (("lbx", lbx), ("ubx", ubx), ("lbu", lbu), ("ubu", ubu), ("lg", lg), ("ug", ug)):
                finite = np.isfinite(val)
                fields[key].append(dp(np.where(finite, val, 0.0)))
                sides.append((key, dp(finite.astype(float))))
            masks.append(sides)
        arrays = []
        for key, vals in fields.items():
            elem = C.POINTER(C.c_int) if key.startswith("idx") else C.POINTER(C.c_double)
            arr = (elem * len(vals))(*vals)
            keep.append(arr)
            arrays.append(arr)
        L = self.L
        L.d_ocp_qp_set_all(*arrays, self.qp)
        for k, sides in enumerate(masks):
            for key, ptr in sides:
                getattr(L, f"d_ocp_qp_set_{key}_mask")(k, ptr, self.qp)
        self._keep = keep
        return const

    def solve(self) -> tuple:
        """One timed solve: (time [µs], status, iterations, objective w/o constants, residuals)."""
        L = self.L
        t0 = time.perf_counter_ns()
        L.d_ocp_qp_ipm_solve(self.qp, self.sol, self.arg, self.ws)
        t1 = time.perf_counter_ns()
        st, it = C.c_int(), C.c_int()
        L.d_ocp_qp_ipm_get_status(self.ws, C.byref(st))
        L.d_ocp_qp_ipm_get_iter(self.ws, C.byref(it))
        vals = {}
        for name in ("max_res_stat", "max_res_eq", "max_res_ineq", "max_res_comp", "obj"):
            v = C.c_double()
            getattr(L, f"d_ocp_qp_ipm_get_{name}")(self.ws, C.byref(v))
            vals[name] = v.value
        return (t1 - t0) / 1e3, STATUS.get(st.value, str(st.value)), it.value, vals


def _shape(qp: dict, i: int) -> tuple:
    for key in ("nx", "x0", "stages"):
        if key not in qp:
            raise InputError(f"qps[{i}]: missing key '{key}'")
    shape = []
    for k, st in enumerate(qp["stages"]):
        for key in ("nu", "ng", "soft"):
            if key not in st:
                raise InputError(f"qps[{i}].stages[{k}]: missing key '{key}'")
        soft_rows = [j for j, s in enumerate(st["soft"]) if s is not None]
        shape.append((int(st["nu"]), int(st["ng"]), tuple(soft_rows)))
    return int(qp["nx"]), tuple(shape)


def _finite_or_none(v: float):
    return v if math.isfinite(v) else None


def run(data: dict) -> dict:
    """Solves every QP of `data` (module docs) with HPIPM in each mode."""
    for key in ("settings", "qps"):
        if key not in data:
            raise InputError(f"missing key '{key}'")
    unknown = set(data) - {"settings", "qps", "repeats", "modes"}
    if unknown:
        raise InputError(f"unknown key(s) {sorted(unknown)}")
    settings = data["settings"]
    for key in ("tol_stat", "tol_eq", "tol_ineq", "tol_comp", "max_iter"):
        if key not in settings:
            raise InputError(f"settings: missing key '{key}'")
    repeats = int(data.get("repeats", 1))
    if repeats < 1:
        raise InputError("repeats: must be >= 1")
    modes = data.get("modes", ["SPEED"])
    for m in modes:
        if m not in MODES:
            raise InputError(f"modes: unknown HPIPM mode {m!r} (one of {sorted(MODES)})")
    hp = Hpipm()
    out: Dict[str, list] = {}
    for mode in modes:
        solvers: Dict[tuple, HpipmQp] = {}
        rows = []
        for i, qp in enumerate(data["qps"]):
            nx, shape = _shape(qp, i)
            solver = solvers.get((nx, shape))
            if solver is None:
                solver = solvers[(nx, shape)] = HpipmQp(hp, list(shape), nx, settings, mode)
            const = solver.set_data(qp, i)
            times = []
            for _ in range(repeats):
                us, status, iters, vals = solver.solve()
                times.append(us)
            rows.append({
                "status": status,
                "iterations": iters,
                "solve_us": statistics.median(times),
                "objective": _finite_or_none(vals["obj"] + const),
                "res_stat": _finite_or_none(vals["max_res_stat"]),
                "res_eq": _finite_or_none(vals["max_res_eq"]),
                "res_ineq": _finite_or_none(vals["max_res_ineq"]),
                "res_comp": _finite_or_none(vals["max_res_comp"]),
            })
        out[mode] = rows
    return {
        "casadi_version": ca.__version__,
        "library_dir": library_dir(),
        "blasfeo_target": hp.blasfeo_target(),
        "ric_alg": RIC_ALG,
        "repeats": repeats,
        "modes": out,
    }


def run_cli(input_path: str, output_path: str) -> None:
    """``python -m codegen hpipm-qp --input F --output G``."""
    data = read_json_object(input_path)
    try:
        result = run(data)
    except InputError as err:
        raise InputError(f"{input_path}: {err}") from err
    with open(output_path, "w") as fh:
        json.dump(result, fh)

"""The optimal control problem description.

An :class:`Ocp` is a multiple-shooting OCP over stages ``k = 0..N`` with per-stage parameters::

    min   sum_{k<N} l(x_k, u_k, p_k) + l_N(x_N, p_N)
    s.t.  x_{k+1} = F(x_k, u_k, p_k)                    k = 0..N-1
          lb <= h_i(x_k, u_k, p_k) <= ub                 on each row's stages (soft rows: + slack)
          state / input simple bounds                   on each bound's stages
          x_0 = measured state

with ``l = 0.5 |r(x,u,p)|^2 + (extra nonlinear terms)`` and likewise ``l_N``; ``F`` is the chosen
integrator applied to the continuous dynamics over one interval ``tau``.

Declarations return CasADi ``SX`` symbols the model builds its expressions from, and record the
file and line they were called from (see :mod:`codegen.errors`). Cheap local checks raise
:class:`~codegen.errors.ModelError` at the declaration; :meth:`Ocp.validate` checks the whole
problem (unknown symbols, dimensions, u-dependent terminal rows, ...) and reports every problem
found in one error.
"""

from __future__ import annotations

import json
import keyword
import math
import re
from dataclasses import dataclass, field
from typing import Dict, List, Optional, Sequence, Tuple, Union

import casadi as ca

from .errors import Diagnostic, ModelError, SourceLocation, caller_location

Number = Union[int, float]
ExprLike = Union[ca.SX, Number, Sequence]

_IDENT = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
# Names become Rust struct fields and C identifiers in the generated bindings.
_RESERVED = set(keyword.kwlist) | {
    "as", "async", "await", "box", "break", "const", "continue", "crate", "dyn", "else", "enum",
    "extern", "false", "fn", "for", "if", "impl", "in", "let", "loop", "match", "mod", "move",
    "mut", "pub", "ref", "return", "self", "Self", "static", "struct", "super", "trait", "true",
    "type", "unsafe", "use", "where", "while", "abstract", "become", "do", "final", "macro",
    "override", "priv", "typeof", "unsized", "virtual", "yield", "try", "union",
    "int", "double", "float", "char", "long", "short", "void", "auto", "register", "sizeof",
}


# --------------------------------------------------------------------------------------------
# Integrators
# --------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Rk4:
    """Explicit Runge-Kutta 4 with ``substeps`` equal steps per interval, zero-order hold on u, p."""

    substeps: int = 1
    method = "rk4"

    def discretize(self, f, x, u, p, tau: float):
        h = tau / self.substeps
        xk = x
        for _ in range(self.substeps):
            k1 = f(xk, u, p)
            k2 = f(xk + h / 2 * k1, u, p)
            k3 = f(xk + h / 2 * k2, u, p)
            k4 = f(xk + h * k3, u, p)
            xk = xk + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        return xk


@dataclass(frozen=True)
class ExplicitEuler:
    """Explicit Euler with ``substeps`` equal steps per interval (for tests and toy models)."""

    substeps: int = 1
    method = "euler"

    def discretize(self, f, x, u, p, tau: float):
        h = tau / self.substeps
        xk = x
        for _ in range(self.substeps):
            xk = xk + h * f(xk, u, p)
        return xk


Integrator = Union[Rk4, ExplicitEuler]


@dataclass(frozen=True)
class SoftPenalty:
    """Soft-constraint option: each finite side of the row gets a slack ``s >= 0`` that costs
    ``l1 * s + 0.5 * l2 * s^2`` (matches ``SoftPenalty`` in ``runtime/src/kernel.rs``).

    ``l1`` should exceed the largest multiplier the hard constraint would have, so that the soft
    problem has the hard problem's solution whenever that one is feasible (exact penalty)."""

    l1: float
    l2: float = 0.0


# --------------------------------------------------------------------------------------------
# Declared items
# --------------------------------------------------------------------------------------------

@dataclass
class Variable:
    """A state or an input component."""

    name: str
    description: str
    symbol: ca.SX
    location: SourceLocation


@dataclass
class Parameter:
    """A per-stage run-time parameter (a column vector of ``size``)."""

    name: str
    size: int
    default: List[float]
    description: str
    symbol: ca.SX
    location: SourceLocation
    offset: int = 0


@dataclass
class CostTerm:
    """A residual block (vector, enters as 0.5|r|^2) or an extra nonlinear term (scalar)."""

    name: str
    expr: ca.SX
    kind: str  # "residual" | "extra"
    terminal: bool
    location: SourceLocation


@dataclass
class Constraint:
    """One nonlinear inequality row ``lb <= h(x,u,p) <= ub`` on stages ``first..last``."""

    name: str
    group: str
    expr: ca.SX
    lb: float
    ub: float
    first_stage: int
    last_stage: int
    soft: Optional[SoftPenalty]
    location: SourceLocation
    depends_on_u: bool = False


@dataclass
class SimpleBound:
    """``lb <= x[index]`` (or ``u[index]``) ``<= ub`` on stages ``first..last``."""

    kind: str  # "state" | "input"
    name: str
    index: int
    lb: float
    ub: float
    first_stage: int
    last_stage: int
    location: SourceLocation


@dataclass
class Dynamics:
    expr: ca.SX
    integrator: Optional[Integrator]  # None: `expr` is already the discrete map
    location: SourceLocation


# --------------------------------------------------------------------------------------------
# The OCP
# --------------------------------------------------------------------------------------------

def _to_sx(value, what: str, loc: SourceLocation) -> ca.SX:
    """Convert a scalar / list / numpy array / SX to an SX column; MX and junk are errors."""
    if isinstance(value, ca.MX):
        raise ModelError.at(loc, f"{what}: got a CasADi MX expression; build models with the SX "
                                 "symbols returned by Ocp.state/input/parameter")
    if isinstance(value, ca.SX):
        return value
    if isinstance(value, (list, tuple)):
        if len(value) == 0:
            return ca.SX(0, 1)
        try:
            return ca.vertcat(*[_to_sx(v, what, loc) for v in value])
        except ModelError:
            raise
        except Exception as exc:  # noqa: BLE001 - turned into a located diagnostic
            raise ModelError.at(loc, f"{what}: cannot stack the list into a column: {exc}") from None
    try:
        return ca.SX(value)
    except Exception:  # noqa: BLE001
        raise ModelError.at(loc, f"{what}: expected a CasADi SX expression or a number, "
                                 f"got {type(value).__name__}") from None


def _nonfinite_constants(expr: ca.SX) -> List[float]:
    """The NaN/infinite numeric constants in the expression graph of ``expr`` (in graph order)."""
    if expr.numel() == 0:
        return []
    fn = ca.Function("nonfinite_scan", ca.symvar(expr), [ca.densify(expr)])
    return [v for v in (fn.instruction_constant(k) for k in range(fn.n_instructions())
                        if fn.instruction_id(k) == ca.OP_CONST) if not math.isfinite(v)]


def _bound_value(value, what: str, loc: SourceLocation, default: float) -> float:
    if value is None:
        return default
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ModelError.at(loc, f"{what}: expected a number or None, got {value!r}") from None
    if math.isnan(v):
        raise ModelError.at(loc, f"{what} is NaN")
    return v


class Ocp:
    """An optimal control problem description (see the module docstring for the mathematics).

    Parameters
    ----------
    horizon:
        Number of shooting intervals ``N`` (stages ``0..N``).
    tau:
        Interval length [s]; the discrete dynamics integrate over ``tau``.
    display_name:
        Human-readable name for CLIs and reports (the C/Rust identifier is the model file stem).
    description:
        Free text, copied into the manifest options.

    Example
    -------
    >>> ocp = Ocp(horizon=10, tau=0.1)
    >>> p = ocp.state("p", "position [m]"); v = ocp.state("v", "velocity [m/s]")
    >>> a = ocp.input("a", "acceleration [m/s^2]")
    >>> ocp.set_dynamics([v, a], Rk4(substeps=1))
    >>> ocp.add_stage_residual([p, 0.1 * a], name="tracking")
    >>> ocp.bound_input("a", -1, 1)
    """

    def __init__(self, horizon: int, tau: float, display_name: Optional[str] = None,
                 description: str = "") -> None:
        loc = caller_location()
        if isinstance(horizon, bool) or not isinstance(horizon, int) or horizon < 1:
            raise ModelError.at(loc, f"horizon must be a positive integer, got {horizon!r}")
        try:
            tau_f = float(tau)
        except (TypeError, ValueError):
            raise ModelError.at(loc, f"tau must be a number, got {tau!r}") from None
        if not math.isfinite(tau_f) or tau_f <= 0:
            raise ModelError.at(loc, f"tau must be finite and > 0, got {tau!r}")
        self.horizon = horizon
        self.tau = tau_f
        self.display_name = display_name
        self.description = description
        self.location = loc
        #: Free-form model options copied into the manifest (must be JSON-serialisable).
        self.options: Dict[str, object] = {}
        self.states: List[Variable] = []
        self.inputs: List[Variable] = []
        self.parameters: List[Parameter] = []
        self.cost_terms: List[CostTerm] = []
        self.constraints: List[Constraint] = []
        self.bounds: List[SimpleBound] = []
        self.dynamics: Optional[Dynamics] = None
        self._names: Dict[str, SourceLocation] = {}
        self._constraint_names: Dict[str, SourceLocation] = {}

    # ---- symbols ------------------------------------------------------------------------

    def _new_name(self, name, what: str, loc: SourceLocation) -> str:
        if not isinstance(name, str) or not _IDENT.match(name):
            raise ModelError.at(loc, f"{what} name {name!r} is not an identifier "
                                     "([A-Za-z_][A-Za-z0-9_]*)")
        if name in _RESERVED:
            raise ModelError.at(loc, f"{what} name `{name}` is a reserved word in Rust, C or Python")
        if name in self._names:
            raise ModelError.at(loc, f"duplicate name `{name}` ({what}); first declared at "
                                     f"{self._names[name]}")
        self._names[name] = loc
        return name

    def state(self, name: str, description: str = "") -> ca.SX:
        """Declare the next state component; returns its scalar SX symbol."""
        loc = caller_location()
        self._new_name(name, "state", loc)
        sym = ca.SX.sym(name)
        self.states.append(Variable(name, description, sym, loc))
        return sym

    def input(self, name: str, description: str = "") -> ca.SX:
        """Declare the next input (control) component; returns its scalar SX symbol."""
        loc = caller_location()
        self._new_name(name, "input", loc)
        sym = ca.SX.sym(name)
        self.inputs.append(Variable(name, description, sym, loc))
        return sym

    def parameter(self, name: str, size: int = 1, default: Union[Number, Sequence[Number]] = 0.0,
                  description: str = "") -> ca.SX:
        """Declare a per-stage run-time parameter of ``size`` components (an SX column).

        ``default`` is a number (used for every component) or a sequence of ``size`` numbers;
        every default must be finite. Stage ``k`` of the horizon has its own parameter vector.
        """
        loc = caller_location()
        self._new_name(name, "parameter", loc)
        if isinstance(size, bool) or not isinstance(size, int) or size < 1:
            raise ModelError.at(loc, f"parameter `{name}`: size must be a positive integer, got {size!r}")
        if isinstance(default, (int, float)) and not isinstance(default, bool):
            values = [float(default)] * size
        else:
            try:
                values = [float(v) for v in default]  # type: ignore[union-attr]
            except (TypeError, ValueError):
                raise ModelError.at(loc, f"parameter `{name}`: default must be a number or a "
                                         f"sequence of {size} numbers, got {default!r}") from None
            if len(values) != size:
                raise ModelError.at(loc, f"parameter `{name}`: default has {len(values)} values, "
                                         f"size is {size}")
        bad = [i for i, v in enumerate(values) if not math.isfinite(v)]
        if bad:
            raise ModelError.at(loc, f"parameter `{name}`: default[{bad[0]}] = {values[bad[0]]} "
                                     "is not finite")
        offset = sum(q.size for q in self.parameters)
        sym = ca.SX.sym(name, size)
        self.parameters.append(Parameter(name, size, values, description, sym, loc, offset))
        return sym

    @property
    def x(self) -> ca.SX:
        """All states stacked (nx x 1)."""
        return ca.vertcat(*[s.symbol for s in self.states]) if self.states else ca.SX(0, 1)

    @property
    def u(self) -> ca.SX:
        """All inputs stacked (nu x 1)."""
        return ca.vertcat(*[s.symbol for s in self.inputs]) if self.inputs else ca.SX(0, 1)

    @property
    def p(self) -> ca.SX:
        """All parameters stacked (np x 1), in declaration order (see ``Parameter.offset``)."""
        return ca.vertcat(*[q.symbol for q in self.parameters]) if self.parameters else ca.SX(0, 1)

    @property
    def nx(self) -> int:
        return len(self.states)

    @property
    def nu(self) -> int:
        return len(self.inputs)

    @property
    def np(self) -> int:
        return sum(q.size for q in self.parameters)

    # ---- dynamics -----------------------------------------------------------------------

    def set_dynamics(self, xdot: ExprLike, integrator: Integrator = Rk4()) -> None:
        """Continuous dynamics ``x' = f_c(x, u, p)`` (an nx column or list of nx expressions);
        the discrete ``F`` is ``integrator`` applied over ``tau``."""
        loc = caller_location()
        if self.dynamics is not None:
            raise ModelError.at(loc, f"dynamics already set at {self.dynamics.location}")
        if not isinstance(integrator, (Rk4, ExplicitEuler)):
            raise ModelError.at(loc, f"integrator must be Rk4(...) or ExplicitEuler(...), got {integrator!r}")
        if isinstance(integrator.substeps, bool) or not isinstance(integrator.substeps, int) \
                or integrator.substeps < 1:
            raise ModelError.at(loc, f"integrator substeps must be a positive integer, got "
                                     f"{integrator.substeps!r}")
        self.dynamics = Dynamics(_to_sx(xdot, "dynamics", loc), integrator, loc)

    def set_discrete_dynamics(self, x_next: ExprLike) -> None:
        """Discrete dynamics ``x_{k+1} = F(x_k, u_k, p_k)`` given directly (no integrator)."""
        loc = caller_location()
        if self.dynamics is not None:
            raise ModelError.at(loc, f"dynamics already set at {self.dynamics.location}")
        self.dynamics = Dynamics(_to_sx(x_next, "discrete dynamics", loc), None, loc)

    # ---- costs --------------------------------------------------------------------------

    def _cost(self, expr, name, kind, terminal) -> None:
        loc = caller_location()
        what = f"{'terminal' if terminal else 'stage'} {kind} `{name}`"
        self.cost_terms.append(CostTerm(name or kind, _to_sx(expr, what, loc), kind, terminal, loc))

    def add_stage_residual(self, r: ExprLike, name: str = "residual") -> None:
        """Append rows to the stage residual ``r(x,u,p)``; the stage cost gets ``0.5 |r|^2``.
        Declaring any residual enables the Gauss-Newton Hessian (``hess_gn``)."""
        self._cost(r, name, "residual", False)

    def add_stage_cost(self, expr: ExprLike, name: str = "cost") -> None:
        """Add a scalar nonlinear term to the stage cost ``l(x,u,p)`` (kept exact under GN)."""
        self._cost(expr, name, "extra", False)

    def add_terminal_residual(self, r: ExprLike, name: str = "residual") -> None:
        """Append rows to the terminal residual ``r_N(x,p)`` (must not depend on u)."""
        self._cost(r, name, "residual", True)

    def add_terminal_cost(self, expr: ExprLike, name: str = "cost") -> None:
        """Add a scalar nonlinear term to the terminal cost ``l_N(x,p)`` (must not depend on u)."""
        self._cost(expr, name, "extra", True)

    def add_stage_least_squares(self, y: ExprLike, ref: ExprLike = 0.0, W=None, *,
                                scale_by_tau: Optional[bool] = None,
                                name: str = "least_squares") -> None:
        """Add the weighted least-squares stage term ``s * 0.5 * (y - ref)^T W (y - ref)``.

        ``y`` is an expression column (or list) of ``n`` rows in x, u, p; ``ref`` a number, ``n``
        numbers or an SX column (e.g. a parameter); ``W`` the weight: ``None`` (identity), a
        number (``w * I``), ``n`` numbers or parameter expressions (diagonal), or an ``n x n``
        symmetric positive semi-definite numeric matrix (list of rows, numpy array, ``ca.DM``).

        ``scale_by_tau`` must be given, because toolchains differ here:

        * ``True``: ``s = tau``. The stage costs then sum to a Riemann sum of the integral
          ``int 0.5 |y - ref|_W^2 dt`` over the horizon, the convention of acados and FORCES PRO
          for a continuous-time cost; port their weight matrices with ``True``.
        * ``False``: ``s = 1``. The term enters each stage as written, like
          :meth:`add_stage_residual` and :meth:`add_stage_cost` (this toolchain's convention).

        The term is stored as the residual ``sqrt(s) * L^T (y - ref)`` with ``W = L L^T``, so it
        enables the Gauss-Newton Hessian like any residual.
        """
        loc = caller_location()
        what = f"stage least-squares term `{name}`"
        if not isinstance(scale_by_tau, bool):
            raise ModelError.at(loc, f"{what}: pass scale_by_tau=True (cost tau * 0.5|y - ref|_W^2 "
                                     "per stage, the acados/FORCES PRO convention) or scale_by_tau="
                                     "False (0.5|y - ref|_W^2 per stage, as add_stage_residual)")
        r = self._weighted_residual(y, ref, W, self.tau if scale_by_tau else 1.0, what, loc)
        self.cost_terms.append(CostTerm(name, r, "residual", False, loc))

    def add_terminal_least_squares(self, y: ExprLike, ref: ExprLike = 0.0, W=None,
                                   name: str = "least_squares") -> None:
        """Add ``0.5 * (y - ref)^T W (y - ref)`` to the terminal cost (``y``, ``ref``, ``W`` as in
        :meth:`add_stage_least_squares`; x and p only). The terminal cost is never scaled by tau."""
        loc = caller_location()
        r = self._weighted_residual(y, ref, W, 1.0, f"terminal least-squares term `{name}`", loc)
        self.cost_terms.append(CostTerm(name, r, "residual", True, loc))

    def _weighted_residual(self, y, ref, W, scale: float, what: str, loc: SourceLocation) -> ca.SX:
        """``sqrt(scale) * L^T (y - ref)`` with ``W = L L^T`` (see add_stage_least_squares)."""
        import numpy as np  # a dependency of casadi

        yv = _to_sx(y, f"{what}: y", loc)
        if yv.shape[1] != 1 or yv.shape[0] == 0:
            raise ModelError.at(loc, f"{what}: y must be a non-empty column, got {yv.shape[0]}x{yv.shape[1]}")
        n = yv.shape[0]
        if isinstance(ref, (int, float)) and not isinstance(ref, bool):
            refv = ca.SX.ones(n, 1) * float(ref)
        else:
            refv = _to_sx(ref, f"{what}: ref", loc)
        if refv.shape != (n, 1):
            raise ModelError.at(loc, f"{what}: ref has shape {refv.shape[0]}x{refv.shape[1]}, y has {n} rows")
        e = yv - refv
        root = math.sqrt(scale)

        def finite(vals, label):
            bad = [v for v in vals if not math.isfinite(v)]
            if bad:
                raise ModelError.at(loc, f"{what}: {label} contains the non-finite value {bad[0]}")

        if isinstance(W, np.ndarray) and W.ndim == 1:
            W = W.tolist()
        if W is None or (isinstance(W, (int, float)) and not isinstance(W, bool)):
            w = 1.0 if W is None else float(W)
            finite([w], "W")
            if w < 0:
                raise ModelError.at(loc, f"{what}: W = {w:g} is negative")
            return root * math.sqrt(w) * e
        if isinstance(W, ca.SX) and W.shape[1] == 1 or isinstance(W, (list, tuple)) and all(
                not isinstance(v, (list, tuple)) for v in W):
            diag = _to_sx(W, f"{what}: W", loc) if not isinstance(W, ca.SX) else W
            if diag.shape != (n, 1):
                raise ModelError.at(loc, f"{what}: diagonal W has {diag.shape[0]} entries, y has {n} rows")
            xu = ca.vertcat(self.x, self.u)
            if xu.shape[0] and ca.depends_on(diag, xu):
                raise ModelError.at(loc, f"{what}: W may depend on parameters only, not on states or inputs")
            rows = []
            for i in range(n):
                wi = diag[i]
                if wi.is_constant():
                    v = float(wi)
                    finite([v], f"W[{i}]")
                    if v < 0:
                        raise ModelError.at(loc, f"{what}: W[{i}] = {v:g} is negative")
                    rows.append(root * math.sqrt(v) * e[i])
                else:
                    rows.append(root * ca.sqrt(wi) * e[i])
            return ca.vertcat(*rows)
        try:
            mat = np.array(ca.DM(W) if not isinstance(W, np.ndarray) else W, dtype=float)
        except Exception:  # noqa: BLE001 - turned into a located diagnostic
            raise ModelError.at(loc, f"{what}: W must be None, a number, a diagonal of {n} entries "
                                     f"or a numeric {n}x{n} matrix, got {type(W).__name__}") from None
        if mat.shape != (n, n):
            raise ModelError.at(loc, f"{what}: W has shape {mat.shape[0]}x{mat.shape[1] if mat.ndim > 1 else 1}, "
                                     f"expected {n}x{n}")
        finite(mat.ravel().tolist(), "W")
        scale_w = max(1.0, float(np.abs(mat).max()))
        if float(np.abs(mat - mat.T).max()) > 1e-12 * scale_w:
            raise ModelError.at(loc, f"{what}: W is not symmetric")
        lam, vec = np.linalg.eigh(mat)
        if float(lam.min()) < -1e-12 * scale_w:
            raise ModelError.at(loc, f"{what}: W is not positive semi-definite (eigenvalue {lam.min():g})")
        # W = V diag(lam) V^T = L L^T with L = V diag(sqrt(lam)); rows of L^T for lam > 0 only.
        lt = [np.sqrt(l) * vec[:, j] for j, l in enumerate(lam) if l > 1e-15 * scale_w]
        if not lt:
            return ca.SX(0, 1)
        return root * ca.mtimes(ca.DM(np.array(lt)), e)

    # ---- constraints --------------------------------------------------------------------

    def _stage_range(self, what, first, last, lo, hi, loc) -> Tuple[int, int]:
        for label, v in (("first_stage", first), ("last_stage", last)):
            if isinstance(v, bool) or not isinstance(v, int):
                raise ModelError.at(loc, f"{what}: {label} must be an integer, got {v!r}")
        if not (lo <= first <= last <= hi):
            raise ModelError.at(loc, f"{what}: bad stage range {first}..{last} (need "
                                     f"{lo} <= first_stage <= last_stage <= {hi})")
        return first, last

    def constraint(self, name: str, expr: ExprLike, lb: Optional[Number] = None,
                   ub: Optional[Number] = None, first_stage: int = 0,
                   last_stage: Optional[int] = None, soft: Optional[SoftPenalty] = None,
                   group: Optional[str] = None) -> None:
        """Declare one nonlinear inequality row ``lb <= h(x,u,p) <= ub`` (``None`` = infinite).

        The row is enforced on stages ``first_stage..last_stage`` (inclusive). Rows whose range
        reaches ``N`` also go into the terminal function ``h_N(x,p)`` and must not depend on u;
        ``last_stage=None`` means ``N`` for rows that do not depend on u and ``N-1`` for rows
        that do. ``soft=SoftPenalty(l1, l2)`` makes the row soft. ``group`` (default: the name
        up to the first ``[``) is a label for reports, e.g. ``ellipse``.
        """
        loc = caller_location()
        if not isinstance(name, str) or not name or any(c in name for c in '"\\\n'):
            raise ModelError.at(loc, f"constraint name must be a non-empty string without quotes, "
                                     f"backslashes or newlines, got {name!r}")
        what = f"constraint `{name}`"
        if name in self._constraint_names:
            raise ModelError.at(loc, f"duplicate constraint name `{name}`; first declared at "
                                     f"{self._constraint_names[name]}")
        h = _to_sx(expr, what, loc)
        if h.shape != (1, 1):
            raise ModelError.at(loc, f"{what}: expression must be scalar (1x1), got "
                                     f"{h.shape[0]}x{h.shape[1]}; declare one row per call")
        lo = _bound_value(lb, f"{what}: lb", loc, -math.inf)
        hi = _bound_value(ub, f"{what}: ub", loc, math.inf)
        if lo > hi:
            raise ModelError.at(loc, f"{what}: lb {lo:g} > ub {hi:g}")
        if lo == -math.inf and hi == math.inf:
            raise ModelError.at(loc, f"{what}: both bounds are infinite; the row constrains nothing")
        if lo == math.inf or hi == -math.inf:
            raise ModelError.at(loc, f"{what}: bounds [{lo:g}, {hi:g}] admit no value")
        if soft is not None:
            if not isinstance(soft, SoftPenalty):
                raise ModelError.at(loc, f"{what}: soft must be SoftPenalty(l1, l2) or None")
            if not all(math.isfinite(float(v)) and float(v) >= 0 for v in (soft.l1, soft.l2)) \
                    or soft.l1 + soft.l2 <= 0:
                raise ModelError.at(loc, f"{what}: soft penalties must be finite, >= 0 and not both "
                                         f"zero, got l1={soft.l1!r}, l2={soft.l2!r}")
        dep_u = bool(self.nu) and bool(ca.depends_on(h, self.u))
        n = self.horizon
        last = last_stage if last_stage is not None else (n - 1 if dep_u else n)
        first, last = self._stage_range(what, first_stage, last, 0, n, loc)
        grp = group if group is not None else name.split("[", 1)[0]
        self._constraint_names[name] = loc
        self.constraints.append(Constraint(name, grp, h, lo, hi, first, last, soft, loc, dep_u))

    def _bound(self, kind: str, name: str, lb, ub, first_stage, last_stage) -> None:
        loc = caller_location()
        table = self.states if kind == "state" else self.inputs
        names = [v.name for v in table]
        if name not in names:
            raise ModelError.at(loc, f"{kind} bound: unknown {kind} `{name}` (declared {kind}s: "
                                     f"{', '.join(names) or 'none'})")
        what = f"{kind} bound on `{name}`"
        lo = _bound_value(lb, f"{what}: lb", loc, -math.inf)
        hi = _bound_value(ub, f"{what}: ub", loc, math.inf)
        if lo > hi:
            raise ModelError.at(loc, f"{what}: lb {lo:g} > ub {hi:g}")
        if lo == -math.inf and hi == math.inf:
            raise ModelError.at(loc, f"{what}: both bounds are infinite")
        n = self.horizon
        top = n if kind == "state" else n - 1
        first = first_stage if first_stage is not None else (1 if kind == "state" else 0)
        last = last_stage if last_stage is not None else top
        first, last = self._stage_range(what, first, last, 0, top, loc)
        index = names.index(name)
        for b in self.bounds:
            if b.kind == kind and b.index == index and not (last < b.first_stage or b.last_stage < first):
                raise ModelError.at(loc, f"{what}: stages {first}..{last} overlap the bound declared "
                                         f"at {b.location} (stages {b.first_stage}..{b.last_stage})")
        self.bounds.append(SimpleBound(kind, name, index, lo, hi, first, last, loc))

    def bound_state(self, name: str, lb: Optional[Number] = None, ub: Optional[Number] = None,
                    first_stage: Optional[int] = None, last_stage: Optional[int] = None) -> None:
        """Simple bound on state `name` on stages ``first..last`` (default ``1..N``: stage 0 is
        the measured state, which a bound must not make infeasible)."""
        self._bound("state", name, lb, ub, first_stage, last_stage)

    def bound_input(self, name: str, lb: Optional[Number] = None, ub: Optional[Number] = None,
                    first_stage: Optional[int] = None, last_stage: Optional[int] = None) -> None:
        """Simple bound on input `name` on stages ``first..last`` (default ``0..N-1``)."""
        self._bound("input", name, lb, ub, first_stage, last_stage)

    # ---- helpers for users --------------------------------------------------------------

    def parameter_defaults(self) -> List[float]:
        """The default stage parameter vector (np values, declaration order)."""
        return [v for q in self.parameters for v in q.default]

    def parameter_vector(self, **values) -> List[float]:
        """A stage parameter vector from defaults, overridden by name, e.g.
        ``ocp.parameter_vector(u_ref=1.2, obs_x=[12, 70])``."""
        out = self.parameter_defaults()
        by_name = {q.name: q for q in self.parameters}
        for key, val in values.items():
            if key not in by_name:
                raise KeyError(f"unknown parameter `{key}` (known: {', '.join(by_name)})")
            q = by_name[key]
            vals = [float(val)] * q.size if isinstance(val, (int, float)) else [float(v) for v in val]
            if len(vals) != q.size:
                raise ValueError(f"parameter `{key}` has size {q.size}, got {len(vals)} values")
            out[q.offset:q.offset + q.size] = vals
        return out

    # ---- validation ---------------------------------------------------------------------

    def validate(self) -> None:
        """Check the whole problem; raise one :class:`ModelError` listing every problem."""
        diags: List[Diagnostic] = []
        loc0 = self.location
        if not self.states:
            diags.append(Diagnostic("the OCP declares no states", loc0))
        if self.dynamics is None:
            diags.append(Diagnostic("the OCP has no dynamics (call set_dynamics or "
                                    "set_discrete_dynamics)", loc0))
        known = {s.element_hash() for s in ca.symvar(ca.vertcat(self.x, self.u, self.p))} \
            if (self.nx + self.nu + self.np) else set()
        known_x_p = {s.element_hash() for s in ca.symvar(ca.vertcat(self.x, self.p))} \
            if (self.nx + self.np) else set()

        def free_symbols(expr, allowed) -> List[str]:
            return sorted({str(s) for s in ca.symvar(expr) if s.element_hash() not in allowed})

        def check_expr(expr, what, loc, allowed, allowed_desc) -> None:
            bad = free_symbols(expr, allowed)
            if bad:
                diags.append(Diagnostic(f"{what} uses symbols that are not {allowed_desc} of this "
                                        f"OCP: {', '.join(bad)}", loc))

        if self.dynamics is not None:
            d = self.dynamics
            kind = "continuous dynamics" if d.integrator is not None else "discrete dynamics"
            if d.expr.shape != (self.nx, 1):
                diags.append(Diagnostic(f"{kind} has shape {d.expr.shape[0]}x{d.expr.shape[1]}, "
                                        f"expected {self.nx}x1 (one row per state)", d.location))
            check_expr(d.expr, kind, d.location, known, "states, inputs or parameters")

        for t in self.cost_terms:
            where = "terminal" if t.terminal else "stage"
            what = f"{where} {'residual' if t.kind == 'residual' else 'cost term'} `{t.name}`"
            if t.kind == "extra" and t.expr.shape != (1, 1):
                diags.append(Diagnostic(f"{what} must be scalar, got {t.expr.shape[0]}x"
                                        f"{t.expr.shape[1]}", t.location))
            if t.kind == "residual" and t.expr.shape[1] != 1 and t.expr.shape[0] > 0:
                diags.append(Diagnostic(f"{what} must be a column vector, got {t.expr.shape[0]}x"
                                        f"{t.expr.shape[1]}", t.location))
            if t.terminal:
                if self.nu and ca.depends_on(t.expr, self.u):
                    diags.append(Diagnostic(f"{what} depends on the inputs; terminal terms may only "
                                            "use states and parameters", t.location))
                else:
                    check_expr(t.expr, what, t.location, known_x_p, "states or parameters")
            else:
                check_expr(t.expr, what, t.location, known, "states, inputs or parameters")

        n = self.horizon
        for c in self.constraints:
            what = f"constraint `{c.name}`"
            if c.depends_on_u and c.last_stage == n:
                diags.append(Diagnostic(f"{what} depends on the inputs but its stages "
                                        f"{c.first_stage}..{c.last_stage} include the terminal "
                                        f"stage N={n}, which has no input; end it at N-1={n - 1}",
                                        c.location))
            check_expr(c.expr, what, c.location, known, "states, inputs or parameters")
        diags.extend(self._nonfinite_diagnostics())
        try:
            json.dumps(self.options)
        except (TypeError, ValueError) as exc:
            diags.append(Diagnostic(f"ocp.options is not JSON-serialisable: {exc}", loc0))
        if diags:
            raise ModelError(diags)

    def _nonfinite_diagnostics(self) -> List[Diagnostic]:
        """A diagnostic for every expression holding a NaN or infinite constant (e.g. a weight
        computed as ``0 * inf`` or read as ``float("nan")``), at the line that declared it: such
        a model would otherwise generate and fail only at the first solve."""
        items: List[Tuple[str, ca.SX, SourceLocation, List[str]]] = []
        if self.dynamics is not None:
            kind = "continuous dynamics" if self.dynamics.integrator is not None else "discrete dynamics"
            items.append((kind, self.dynamics.expr, self.dynamics.location,
                          [f"row {i} (state `{v.name}`)" for i, v in enumerate(self.states)]))
        for t in self.cost_terms:
            where = "terminal" if t.terminal else "stage"
            items.append((f"{where} {'residual' if t.kind == 'residual' else 'cost term'} `{t.name}`",
                          t.expr, t.location, []))
        for c in self.constraints:
            items.append((f"constraint `{c.name}`", c.expr, c.location, []))
        out = []
        for what, expr, loc, row_names in items:
            if not _nonfinite_constants(expr):
                continue
            rows = [i for i in range(expr.shape[0]) if _nonfinite_constants(expr[i, :])]
            row = rows[0] if rows else 0
            label = row_names[row] if row < len(row_names) else (f"row {row}" if expr.shape[0] > 1 else "")
            value = _nonfinite_constants(expr[row, :] if rows else expr)[0]
            out.append(Diagnostic(f"{what}{' ' + label if label else ''} contains the non-finite "
                                  f"constant {value}; it would make every solve fail", loc))
        return out

    # ---- derived quantities (valid after validate()) ------------------------------------

    def stage_rows(self) -> List[Constraint]:
        """Rows of h(x,u,p): constraints enforced on at least one stage < N."""
        return [c for c in self.constraints if c.first_stage <= self.horizon - 1]

    def terminal_rows(self) -> List[Constraint]:
        """Rows of h_N(x,p): constraints whose range reaches stage N."""
        return [c for c in self.constraints if c.last_stage == self.horizon]

    def residual(self, terminal: bool) -> ca.SX:
        """The stacked residual (stage or terminal); 0 x 1 when none was declared."""
        rs = [t.expr for t in self.cost_terms if t.kind == "residual" and t.terminal == terminal]
        return ca.vertcat(*rs) if rs else ca.SX(0, 1)

    def extra_cost(self, terminal: bool) -> ca.SX:
        """Sum of the extra (non-least-squares) cost terms."""
        total = ca.SX(1, 1)
        for t in self.cost_terms:
            if t.kind == "extra" and t.terminal == terminal:
                total = total + t.expr
        return total

    def cost(self, terminal: bool) -> ca.SX:
        """``0.5 |r|^2 + extra``."""
        r = self.residual(terminal)
        return 0.5 * ca.dot(r, r) + self.extra_cost(terminal) if r.shape[0] else self.extra_cost(terminal)

    def has_gauss_newton(self) -> bool:
        return any(t.kind == "residual" for t in self.cost_terms)

    def continuous_function(self) -> ca.Function:
        """``f_c(x, u, p)`` as a CasADi Function (continuous dynamics only)."""
        assert self.dynamics is not None and self.dynamics.integrator is not None
        return ca.Function("f_c", [self.x, self.u, self.p], [self.dynamics.expr])

    def discrete_dynamics(self) -> ca.SX:
        """``F(x, u, p)``: the integrator applied over tau (or the given discrete map)."""
        assert self.dynamics is not None
        d = self.dynamics
        if d.integrator is None:
            return d.expr
        f = self.continuous_function()
        return d.integrator.discretize(f, self.x, self.u, self.p, self.tau)

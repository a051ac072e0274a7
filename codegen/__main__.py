"""Command line: ``python -m codegen <command> ...``.

Commands
--------
``generate --model models/X.py --out DIR``
    validate, write ``DIR/<X>_<role>.c`` (one kernel per file) and ``DIR/manifest.json``.
``check --model models/X.py``
    validate only; prints a one-line summary.
``ipopt-solve --model models/X.py --input snap.json --output out.json``
    solve one snapshot with the IPOPT reference (see :mod:`codegen.ipopt`).
``ipopt-replay --model models/X.py --input in.json --output out.json``
    replay a closed-loop sequence of snapshots with warm starts.
``hpipm-qp --input qps.json --output out.json``
    solve structured QPs with CasADi's HPIPM (the QP solver's reference, :mod:`codegen.hpipm`).

Exit status: 0 success; 1 the model raised a Python exception, or bad command input;
2 the model is invalid (every problem is printed as ``<file>:<line>: error: <message>``).
"""

from __future__ import annotations

import argparse
import sys
import time

import casadi as ca

from . import CASADI_VERSION
from .errors import ModelError
from .loader import ModelLoadError, load_model


def _load(path: str):
    model = load_model(path)
    model.ocp.validate()
    return model


def _cmd_check(args) -> int:
    m = _load(args.model)
    o = m.ocp
    print(f"{m.name}: ok (nx={o.nx} nu={o.nu} np={o.np} nh={len(o.stage_rows())} "
          f"nh_e={len(o.terminal_rows())} N={o.horizon} tau={o.tau:g} "
          f"gauss_newton={'yes' if o.has_gauss_newton() else 'no'})")
    return 0


def _cmd_generate(args) -> int:
    from .generate import generate

    t0 = time.perf_counter()
    m = _load(args.model)
    man = generate(m.ocp, m.name, args.out, m.model_file, m.source_files, m.models_root)
    if not args.quiet:
        d = man["dims"]
        print(f"{m.name}: wrote {len(man['functions'])} kernels + manifest.json to {args.out} "
              f"(nx={d['nx']} nu={d['nu']} np={d['np']} nh={d['nh']} nh_e={d['nh_e']}) "
              f"in {time.perf_counter() - t0:.2f} s")
    return 0


def _cmd_ipopt(args, replay: bool) -> int:
    # Imported here: generation must not read ipopt.py (it is outside the input hash, see
    # generate.GENERATION_FILES), and solver_gen's embedded copy of the package lacks it.
    from . import ipopt

    m = _load(args.model)
    try:
        ipopt.run_cli(m, args.input, args.output, replay=replay)
    except ipopt.InputError as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    return 0


def _cmd_hpipm(args) -> int:
    # Imported here, as ipopt.py: not a generation input.
    from . import hpipm

    try:
        hpipm.run_cli(args.input, args.output)
    except hpipm.InputError as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    return 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m codegen", description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    g = sub.add_parser("generate", help="validate and emit C kernels + manifest.json")
    g.add_argument("--model", required=True)
    g.add_argument("--out", required=True)
    g.add_argument("--quiet", action="store_true")
    c = sub.add_parser("check", help="validate only")
    c.add_argument("--model", required=True)
    for cmd, helptext in (("ipopt-solve", "solve one snapshot with IPOPT"),
                          ("ipopt-replay", "replay a closed-loop snapshot sequence with IPOPT")):
        s = sub.add_parser(cmd, help=helptext)
        s.add_argument("--model", required=True)
        s.add_argument("--input", required=True)
        s.add_argument("--output", required=True)
    h = sub.add_parser("hpipm-qp", help="solve structured QPs with HPIPM (QP reference)")
    h.add_argument("--input", required=True)
    h.add_argument("--output", required=True)
    args = parser.parse_args(argv)
    if ca.__version__ != CASADI_VERSION:
        print(f"warning: casadi {ca.__version__} found, the toolchain is pinned to {CASADI_VERSION}",
              file=sys.stderr)
    try:
        if args.command == "check":
            return _cmd_check(args)
        if args.command == "generate":
            return _cmd_generate(args)
        if args.command == "hpipm-qp":
            return _cmd_hpipm(args)
        return _cmd_ipopt(args, replay=args.command == "ipopt-replay")
    except ModelError as err:
        print(err.render(), file=sys.stderr)
        n = len(err.diagnostics)
        print(f"{n} error{'s' if n != 1 else ''} in model {args.model}", file=sys.stderr)
        return 2
    except ModelLoadError as err:
        print(err.first_line, file=sys.stderr)
        if err.details:
            print(err.details, file=sys.stderr, end="")
        return 1


if __name__ == "__main__":
    sys.exit(main())

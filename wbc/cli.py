"""The ``wbc`` command line.

Exit codes: 0 success; 1 the job ran but a target or check failed; 2 bad input
(a configuration or data file, or a command-line argument); 3 an internal error
(a bug: run again with ``--debug`` for the traceback).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

from wbc.errors import WbcError

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT, EXIT_INTERNAL = 0, 1, 2, 3

#: sub-command name -> (help, example, add_arguments, handler)
_COMMANDS: dict[str, tuple[str, str, Callable[[argparse.ArgumentParser], None],
                           Callable[[argparse.Namespace], int]]] = {}


def command(name: str, help: str, example: str):
    """Register a sub-command: decorate ``handler(args) -> exit code``; its
    ``add_arguments`` attribute (set by :func:`arguments`) fills the parser."""

    def deco(handler: Callable[[argparse.Namespace], int]):
        add = getattr(handler, "_add_arguments", lambda p: None)
        _COMMANDS[name] = (help, example, add, handler)
        return handler

    return deco


def arguments(add: Callable[[argparse.ArgumentParser], None]):
    def deco(handler):
        handler._add_arguments = add
        return handler

    return deco


# --------------------------------------------------------------------------- run
def _run_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--stack", default=None, help="task stack YAML (default: tasks/avoid.yaml)")
    p.add_argument("--duration", type=float, default=10.0, help="seconds of simulated time")
    p.add_argument("--out", default="out/run", help="output folder for logs and figures")


@command("run", "run the main job on the built-in default scenario",
         "wbc run --out out/run")
@arguments(_run_args)
def _cmd_run(args: argparse.Namespace) -> int:
    from wbc.demo import run_demo

    return run_demo(stack=args.stack, duration=args.duration, out=args.out)


# ------------------------------------------------------------------------- bench
def _bench_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("sections", nargs="*", help="sections to run (default: all available)")
    p.add_argument("--json", action="store_true", help="print one JSON object keyed by section")
    p.add_argument("--quick", action="store_true", help="fewer repetitions (a smoke run)")


@command("bench", "run benchmark sections and print their figures",
         "wbc bench tick --json")
@arguments(_bench_args)
def _cmd_bench(args: argparse.Namespace) -> int:
    from wbc import bench

    names = args.sections or bench.available()
    unknown = [n for n in names if n not in bench.SECTIONS]
    if unknown:
        raise WbcError(f"unknown bench section(s) {unknown}; known: {sorted(bench.SECTIONS)}")
    missing = [n for n in names if n not in bench.available()]
    if missing:
        raise WbcError(f"bench section(s) {missing} are not built yet; "
                       f"available: {bench.available()}")
    results = {}
    for name in names:
        if args.json:
            # keep stdout pure JSON: tables go to stderr
            old, sys.stdout = sys.stdout, sys.stderr
            try:
                results[name] = bench.run_section(name, quick=args.quick)
            finally:
                sys.stdout = old
        else:
            results[name] = bench.run_section(name, quick=args.quick)
    if args.json:
        print(json.dumps(results, indent=2))
    return EXIT_OK


# -------------------------------------------------------------------- experiment
def _experiment_args(p: argparse.ArgumentParser) -> None:
    from wbc.transport.experiments import EXPERIMENTS

    p.add_argument("name", choices=EXPERIMENTS, help="which experiment")
    p.add_argument("--out", required=True, help="output folder (metrics.json, figures)")
    p.add_argument("--seed", type=int, default=None,
                   help="one partner seed (default: the four partners of Fig. C1, seeds 1-4)")
    p.add_argument("--scenario", default=None,
                   help="scenario YAML (default: scenarios/default.yaml)")
    p.add_argument("--perception", action="store_true",
                   help="obstacles from the depth camera instead of the world's ground truth")


@command("experiment", "run one of the paper's experiments in the simulated world",
         "wbc experiment force-control --out out/fc")
@arguments(_experiment_args)
def _cmd_experiment(args: argparse.Namespace) -> int:
    from wbc.transport.experiments import run_experiment

    res = run_experiment(args.name, args.out, args.seed, args.scenario, args.perception,
                         progress=lambda m: print(f"  {m} ...", file=sys.stderr))
    w = res["worst"]
    print(f"{args.name}: over partners {res['partners']}")
    for k, v in w.items():
        print(f"  {k:28s} {v:.4g}" if isinstance(v, float) else f"  {k:28s} {v}")
    print(f"  metrics: {Path(args.out) / 'metrics.json'}")
    for f in res["figures"]:
        print(f"  figure:  {f}")
    return EXIT_OK


# ------------------------------------------------------------------------- check
def _check_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("files", nargs="+", help="stack or robot YAML files to validate")


@command("check", "validate configuration files without running anything",
         "wbc check tasks/avoid.yaml robots/baxter.yaml")
@arguments(_check_args)
def _cmd_check(args: argparse.Namespace) -> int:
    from wbc.config.check import check_file

    for f in args.files:
        kind = check_file(f)
        print(f"{f}: ok ({kind})")
    return EXIT_OK


# -------------------------------------------------------------------------- main
def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="wbc",
        description="Whole-body control for human-robot cooperative transport "
                    "(DMPs + admittance force control + strict-priority QP).",
        epilog="Exit codes: 0 ok, 1 a check or target failed, 2 bad input, 3 internal error. "
               "Example: wbc run",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--debug", action="store_true", help="show tracebacks on errors")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (help_, example, add, _) in _COMMANDS.items():
        p = sub.add_parser(name, help=help_, description=f"{help_[0].upper()}{help_[1:]}.",
                           epilog=f"Example: {example}")
        add(p)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        args = parser.parse_args(["run", *(argv or [])])
    handler = _COMMANDS[args.command][3]
    try:
        return handler(args)
    except WbcError as exc:
        if args.debug:
            raise
        print(f"wbc {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        return 130
    except Exception as exc:  # pragma: no cover - a bug
        if args.debug:
            raise
        print(f"wbc {args.command}: internal error: {type(exc).__name__}: {exc}\n"
              "run again with --debug for the traceback", file=sys.stderr)
        return EXIT_INTERNAL


if __name__ == "__main__":
    sys.exit(main())

"""``ctransport bench SUITE``: benchmarks that print measured figures and ratios side by side.

Each suite is a function ``run(quick: bool) -> dict`` in a module of ``planner.bench``; the
figures it returns are printed as JSON or as ``key: value`` lines. Benchmarks measure; they never
pass or fail on a timing.
"""

from __future__ import annotations

import argparse
import importlib

from planner.cli.output import print_json, to_jsonable

NAME = "bench"
HELP = "measure performance figures (acoustics, robots, planner, runtime, or all)"

# Suite name -> module in planner.bench providing run(quick) -> dict.
SUITES: dict[str, str] = {
    "acoustics": "planner.bench.acoustics",
    "mpc": "planner.bench.mpc_timing",
    "planner": "planner.bench.planner",
    "runtime": "planner.bench.runtime",
}

# The shipped rigs the planner suite measures (planner.bench.planner.RIGS, repeated here so that
# the parser is built without importing the suite).
RIG_CHOICES: tuple[str, ...] = ("independent", "cooperative", "undocked")

# What ``all`` runs: the planner suite already includes the MPC timing.
ALL_SUITES: tuple[str, ...] = ("acoustics", "planner", "runtime")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("suite", choices=[*SUITES, "all"], help="which benchmark suite to run")
    parser.add_argument("--json", action="store_true", help="print the figures as JSON")
    parser.add_argument("--quick", action="store_true", help="shorter runs, for a smoke check")
    parser.add_argument("--rig", action="append", choices=RIG_CHOICES, metavar="RIG",
                        help="planner suite only: measure the transport quality of this shipped rig alone "
                             f"({', '.join(RIG_CHOICES)}; repeatable), without the suite's other parts")


def _print_lines(figures: dict, prefix: str = "") -> None:
    for key, value in figures.items():
        if isinstance(value, dict):
            _print_lines(value, prefix=f"{prefix}{key}.")
        else:
            print(f"{prefix}{key}: {to_jsonable(value)}")


def run(args: argparse.Namespace) -> int:
    if args.rig and args.suite != "planner":
        raise ValueError(f"--rig {args.rig[0]}: only the planner suite measures rigs (ctransport bench planner --rig ...)")
    names = list(ALL_SUITES) if args.suite == "all" else [args.suite]
    if args.rig:
        results = {"planner": importlib.import_module(SUITES["planner"]).run_rigs(tuple(args.rig), quick=args.quick)}
    else:
        results = {name: importlib.import_module(SUITES[name]).run(quick=args.quick) for name in names}
    if args.json:
        print_json(results)
    else:
        _print_lines(results)
    return 0

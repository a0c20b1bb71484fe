"""The ``sphfsi`` command line: run, check, sweep and structure.

Exit codes: 0 success, 1 the run failed (unstable or interrupted; see summary.json), 2 bad input
(configuration, command line or existing output), with a one-paragraph message and no traceback.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from coupling.commands import EXIT_BAD_INPUT
from coupling.schema import ConfigError


def _add_common(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("case_dir", type=Path, help="case directory holding case.toml")
    parser.add_argument(
        "--set", dest="overrides", action="append", default=[], metavar="SECTION.KEY=VALUE",
        help="override a case.toml key (validated as if it were in the file); repeatable",
    )
    parser.add_argument("--out", type=Path, default=None,
                        help="write outputs here instead of CASE_DIR/output")
    parser.add_argument("--force", action="store_true", help="overwrite existing output")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="sphfsi",
        description="SPH fluid and dolfinx structure: waves and currents on a vertical cylinder.",
    )
    sub = parser.add_subparsers(dest="command", required=True)

    run = sub.add_parser("run", help="run a case")
    _add_common(run)
    run.add_argument("--resume", action="store_true",
                     help="continue from output/checkpoint.h5 up to the current time.end")

    check = sub.add_parser("check", help="validate a case and estimate its cost")
    check.add_argument("case_dir", type=Path)
    check.add_argument("--set", dest="overrides", action="append", default=[],
                       metavar="SECTION.KEY=VALUE")
    check.add_argument("--no-calibrate", action="store_true",
                       help="skip the short timed calibration run")

    sweep = sub.add_parser("sweep", help="run combinations of parameters and tabulate them")
    _add_common(sweep)
    sweep.add_argument("--vary", action="append", default=[], metavar="KEY=V1,V2,...",
                       required=True, help="a key and its values; repeat to combine keys")

    structure = sub.add_parser("structure", help="run the structure alone under its case load")
    _add_common(structure)
    structure.add_argument("--from-fluid", action="store_true",
                           help="load the structure with the stored fluid interface history")
    structure.add_argument("--fluid-run", type=Path, default=None, metavar="RUN_DIR",
                           help="with --from-fluid: take the history from another run's "
                           "output folder, whose fluid inputs must equal this case's (one "
                           "fluid run, many structures)")
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    from coupling import commands

    try:
        if args.command == "run":
            return commands.run(args.case_dir, args.overrides, args.out, args.force, args.resume)
        if args.command == "check":
            return commands.check(args.case_dir, args.overrides, not args.no_calibrate)
        if args.command == "sweep":
            return commands.sweep(args.case_dir, args.overrides, args.vary, args.out, args.force)
        if args.command == "structure":
            return commands.structure(args.case_dir, args.overrides, args.out, args.force,
                                      args.from_fluid, args.fluid_run)
    except ConfigError as exc:
        print(f"sphfsi: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    return EXIT_BAD_INPUT


if __name__ == "__main__":
    sys.exit(main())

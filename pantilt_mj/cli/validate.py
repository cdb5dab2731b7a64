"""``pantilt-mj validate``: scenario files checked (schema, overrides, events) without running them."""

from __future__ import annotations

import argparse
import sys

from ..errors import UserError
from .common import EXIT_USAGE, SCENARIO_HELP, add_command, load


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    s = add_command(subparsers, "validate", "check scenario files without running them",
                    "Check scenario files (schema, plant overrides, events over the whole run) without running "
                    "them; every file is checked and each error reported; exit 2 if any fails. A user's "
                    "controller ('module:Name') is located, not imported, unless --import.", run)
    s.add_argument("files", nargs="+", metavar="SCENARIO", help=SCENARIO_HELP)
    s.add_argument("--merged", action="store_true",
                   help="also print each file as it runs: the scenarios it extends merged in, as TOML")
    s.add_argument("--import", dest="import_code", action="store_true",
                   help="import a user's controller module ('module:Name' kinds) and build its class: this runs "
                        "that module's code (without it, the module's file is only located)")


def run(args: argparse.Namespace) -> int:
    from ..runner import build_loop

    failed = 0
    for p in args.files:
        try:
            sc = load(p)
            for v in sc.variants:  # builds plant, observer and law, and compiles the events over the whole run
                # (one window of it allocated); a user's module found, imported only with --import
                build_loop(sc, v, user_code=args.import_code, keep_record=False)
        except UserError as exc:  # report every bad file, not just the first, and every problem in a file
            for problem in getattr(exc, "problems", [str(exc)]):
                print(f"error: {problem}", file=sys.stderr)
            failed += 1
            continue
        n = len(sc.events)
        print(f"{p}: ok ({', '.join(sc.variants)}" + (f"; {n} event{'s' * (n != 1)}" if n else "") + ")")
        if args.merged:  # the table that runs: what the file extends merged in (scenario.extends)
            from ..scenario.extends import merged_toml

            chain = list(dict.fromkeys(sc.origins.values()))[::-1]  # this file, then what it extends
            print(f"# {p} as it runs: {' extends '.join(str(f) for f in chain)}")
            print(merged_toml(sc.raw))
    if failed and len(args.files) > 1:
        print(f"{failed} of {len(args.files)} files do not validate", file=sys.stderr)
    return EXIT_USAGE if failed else 0


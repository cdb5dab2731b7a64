"""``pantilt-mj gains``: the paper's sufficient stability condition (33), term by term, per variant."""

from __future__ import annotations

import argparse

from .common import SCENARIO_HELP, add_command, load


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    s = add_command(subparsers, "gains", "check the sufficient condition (33)",
                    "Check the paper's sufficient stability condition (33) for each variant's gains, term by term.",
                    run)
    s.add_argument("scenario", metavar="SCENARIO", help=SCENARIO_HELP)


def run(args: argparse.Namespace) -> int:
    from ..control.hybrid import LawConfig, gain_check

    sc = load(args.scenario)
    for v, var in sc.variants.items():
        if sc.controller_for(v).kind != "hybrid":
            print(f"[{v}] {var.label}: controller kind {sc.controller_for(v).kind!r}, condition (33) is the hybrid "
                  "law's; skipped")
            continue
        cfg = LawConfig(**sc.controller_for(v).law_kwargs(), afb=var.afb)
        print(f"[{v}] {var.label}")
        print(gain_check(cfg).format())
    return 0


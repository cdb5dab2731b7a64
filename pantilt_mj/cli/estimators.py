"""``pantilt-mj estimators``: the CHGO against finite differences on the eq (42) trajectory, no plant."""

from __future__ import annotations

import argparse
import inspect

from ..sensing.encoder import EncoderConfig
from ..sensing.estimators import estimator_report, format_report
from .common import NON_NEGATIVE, POSITIVE_INT, SEED, add_command, flag_type, float_where


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    s = add_command(subparsers, "estimators", "CHGO against finite differences on the eq (42) trajectory",
                    "Drive the encoder and each velocity/acceleration estimator (the cascaded high-gain observer, "
                    "finite differences) with the true eq (42) trajectory, no plant; report their errors and lags.",
                    run)
    # the encoder's and the report's own defaults, never restated here
    enc = EncoderConfig()
    report = {k: p.default for k, p in inspect.signature(estimator_report).parameters.items()}
    skip = report["skip"]
    s.add_argument("--counts-per-rev", type=POSITIVE_INT, default=enc.counts_per_rev, metavar="N",
                   help="encoder counts per revolution (default %(default)s)")
    s.add_argument("--noise-counts", type=NON_NEGATIVE, default=enc.noise_counts, metavar="C",
                   help="standard deviation of the encoder noise, counts (default %(default)g)")
    s.add_argument("--duration", type=flag_type(float_where(lambda v: v > skip), f"a number of seconds above {skip:g}"),
                   default=report["duration"], metavar="S",
                   help=f"length, s (default %(default)g; the report's window starts at {skip:g} s)")
    s.add_argument("--seed", type=SEED, default=report["seed"], metavar="N",
                   help="encoder noise seed (default %(default)s)")


def run(args: argparse.Namespace) -> int:
    rep = estimator_report(encoder_config=EncoderConfig(counts_per_rev=args.counts_per_rev,
                                                        noise_counts=args.noise_counts),
                           duration=args.duration, seed=args.seed)
    print(format_report(rep))
    return 0

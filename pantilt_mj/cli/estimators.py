"""``pantilt-mj estimators``: the CHGO against finite differences on the eq (42) trajectory, no plant."""

from __future__ import annotations

import argparse

from ..sensing.encoder import EncoderConfig
from .common import NON_NEGATIVE, POSITIVE_INT, SEED, add_command, flag_type, float_where


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    s = add_command(subparsers, "estimators", "CHGO against finite differences on the eq (42) trajectory",
                    "Drive the encoder and each velocity/acceleration estimator (the cascaded high-gain observer, "
                    "finite differences) with the true eq (42) trajectory, no plant; report their errors and lags.", run)
    enc = EncoderConfig()  # the encoder's own defaults, never restated here
    s.add_argument("--counts-per-rev", type=POSITIVE_INT, default=enc.counts_per_rev, metavar="N",
                   help="encoder counts per revolution (default %(default)s)")
    s.add_argument("--noise-counts", type=NON_NEGATIVE, default=enc.noise_counts, metavar="C",
                   help="standard deviation of the encoder noise, counts (default %(default)g)")
    s.add_argument("--duration", type=flag_type(float_where(lambda v: v > 3.0), "a number of seconds above 3"),
                   default=30.0, metavar="S", help="length, s (default 30; the report's window starts at 3 s)")
    s.add_argument("--seed", type=SEED, default=0, metavar="N", help="encoder noise seed (default 0)")


def run(args: argparse.Namespace) -> int:
    from ..sensing.encoder import EncoderConfig
    from ..sensing.estimators import estimator_report, format_report

    rep = estimator_report(encoder_config=EncoderConfig(counts_per_rev=args.counts_per_rev,
                                                        noise_counts=args.noise_counts),
                           duration=args.duration, seed=args.seed)
    print(format_report(rep))
    return 0


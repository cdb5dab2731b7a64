"""``pantilt-mj plot``: the learning curves of a finished compare, as a PNG (no simulation)."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..errors import UserError
from ..output.files import Outputs
from .common import add_command


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    s = add_command(subparsers, "plot", "learning curves (RMS e and RMS τ per period) of a finished compare, as a PNG",
                    "Draw each variant's RMS position error and RMS torque per period, per axis, from a compare.json "
                    "written by compare (no simulation); e.g. docs/paper_60.png from runs/paper_60/compare.json.", run)
    s.add_argument("compare_json", metavar="COMPARE_JSON", help="a compare.json written by compare")
    s.add_argument("png", metavar="PNG", help="image to write")
    s.add_argument("--variants", metavar="A,B", help="comma-separated variant names (default: all)")
    s.add_argument("--force", action="store_true", help="replace an existing PNG")


def run(args: argparse.Namespace) -> int:
    from ..output.plot import learning_curves

    png = Path(args.png)
    if png.suffix.lower() != ".png":
        raise UserError(f"{png}: the plot must end in .png")
    variants = [v for v in args.variants.split(",") if v] if args.variants else None
    with Outputs(force=args.force) as outputs:
        outputs.add(png)
        names = learning_curves(Path(args.compare_json), outputs.stage(png), variants=variants)
    print(f"wrote {png} ({', '.join(names)})")
    return 0


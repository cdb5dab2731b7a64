"""``pantilt-mj view`` and ``screenshot``: a recording in the Rerun viewer, or rendered headless to a PNG."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..errors import UserError
from ..output.files import Outputs
from .common import POSITIVE_INT, add_command


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    s = add_command(subparsers, "view", "open a recording in the Rerun viewer",
                    "Open a .rrd recording in the Rerun viewer (needs a display: X11 or Wayland on Linux).", run)
    s.add_argument("path", metavar="RRD", help="a recording written by run or compare")

    s = add_command(subparsers, "screenshot", "render a recording in the headless viewer and save a PNG",
                    "Render a recording in a headless Rerun viewer at the end of its run and save a PNG. Needs a "
                    "GPU or software Vulkan (Debian/Ubuntu: apt-get install mesa-vulkan-drivers).", run)
    s.add_argument("rrd", metavar="RRD", help="a recording written by run or compare")
    s.add_argument("png", metavar="PNG", help="image to write (an existing file only with --force)")
    s.add_argument("--force", action="store_true", help="replace an existing PNG (only once the new one is complete)")
    s.add_argument("--width", type=POSITIVE_INT, default=1600, metavar="PX", help="image width, pixels (default 1600)")
    s.add_argument("--height", type=POSITIVE_INT, default=900, metavar="PX", help="image height, pixels (default 900)")


def run(args: argparse.Namespace) -> int:
    return cmd_view(args) if args.command == "view" else cmd_screenshot(args)


def _existing_rrd(path: str) -> Path:
    """A recording that exists and reads as a whole Rerun file (one-line error otherwise, in seconds)."""
    from ..output.recording import check_recording

    p = Path(path)
    check_recording(p)
    return p


def cmd_view(args: argparse.Namespace) -> int:
    from ..output.recording import display_problem, view

    rrd = _existing_rrd(args.path)
    problem = display_problem()
    if problem:
        raise UserError(f"view: {problem}; 'pantilt-mj screenshot {args.path} OUT.png' renders it headless")
    view(rrd)
    return 0


def cmd_screenshot(args: argparse.Namespace) -> int:
    from ..output.recording import screenshot

    png = Path(args.png)
    if png.suffix.lower() != ".png":
        raise UserError(f"{png}: the screenshot must end in .png")
    outputs = Outputs(force=args.force)  # like every command that writes: an existing file only with --force
    outputs.add(png)
    rrd = _existing_rrd(args.rrd)
    with outputs:
        views = screenshot(rrd, outputs.stage(png), width=args.width, height=args.height)
    print(f"wrote {png} ({len(views)} views)")
    return 0


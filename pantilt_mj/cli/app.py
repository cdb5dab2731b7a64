"""The ``pantilt-mj`` command line: the top-level parser, built from a registry of command modules, and ``main``.

Each command lives in a module of its own (``pantilt_mj/cli/<command>.py``) exposing
``add_parser(subparsers)`` and ``run(args) -> int``; registering one is one line in :data:`COMMANDS`.
Exit codes are :mod:`pantilt_mj.cli.common`'s.

Every output goes through one :class:`pantilt_mj.output.files.Outputs` transaction
per command: every input is checked first, then the results are staged beside
their targets and renamed into place together once the command is done.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import os
import signal
import sys
import traceback
from collections.abc import Sequence

from ..errors import UserError
from .common import EXIT_CHECK, EXIT_DIVERGED, EXIT_INTERNAL, EXIT_INTERRUPTED, EXIT_USAGE, Parser

__all__ = ["COMMANDS", "EXIT_CHECK", "EXIT_DIVERGED", "EXIT_INTERNAL", "EXIT_INTERRUPTED", "EXIT_USAGE",
           "build_parser", "main"]

#: the command modules of pantilt_mj/cli/, in the order ``pantilt-mj -h`` lists their commands
COMMANDS = (
    "plant",  # plant, plant-check
    "run",
    "compare",
    "view",  # view, screenshot
    "plot",
    "gains",
    "validate",
    "sweep",  # sweep, sweep-report
    "leaderboard",
    "linear",
    "sensitivity",
    "estimators",
    "tune",
    "experiments",
)

DESCRIPTION = """\
A MuJoCo testbed for Han & Unel's acceleration-based hybrid learning-adaptive
controller on a 2-DOF pan-tilt: does acceleration feedback (AFB) help, by how
much, and when does it stop helping?"""


EPILOG = """\
SCENARIO is a TOML file, or the name of a shipped one (e.g. 'paper', listed
below). Results go to OUT/<scenario>/ (default OUT: runs). 'pantilt-mj COMMAND -h'
describes each command.
Exit codes: 0 ok, 1 a --check expectation failed, 2 bad input (one line, nothing
written), 3 a run diverged or failed, 4 internal error (a bug), 130 interrupted (partial
results in *.partial.* files, previous results untouched)."""


def _shipped_names() -> str:
    from ..library import nested_scenarios, shipped_scenarios

    return ", ".join([*shipped_scenarios(), *nested_scenarios()]) or "none found"


def build_parser() -> argparse.ArgumentParser:
    import textwrap

    shipped = textwrap.fill(f"Shipped scenarios: {_shipped_names()}.", 80)
    from .. import __version__

    p = Parser(prog="pantilt-mj", description=DESCRIPTION, epilog=f"{EPILOG}\n{shipped}",
               formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--version", action="version", version=f"pantilt-mj {__version__}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=Parser, metavar="COMMAND")
    for name in COMMANDS:
        importlib.import_module(f"{__package__}.{name}").add_parser(sub)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    os.environ.setdefault("RUST_LOG", "off")  # rerun-sdk's own log lines; its errors reach us as exceptions
    if hasattr(signal, "SIGXFSZ"):  # a file size limit: get EFBIG (one-line error) rather than being killed
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    # Ctrl-C (SIGINT) ends a run with its partial results even where the parent ignores it (a job started
    # in the background by a shell inherits SIGINT ignored, and Python then leaves it ignored)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        args = build_parser().parse_args(argv)
        with contextlib.ExitStack() as stack:  # the locks a command takes (common.lock), released when it ends
            args.hold = stack.enter_context
            return args.func(args)
    except UserError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except MemoryError:  # an allocation no machine holds: input too large, not a bug
        print("error: out of memory: this needs more memory than there is (a --duration, a grid or a size too "
              "large?); nothing already written was replaced", file=sys.stderr)
        return EXIT_USAGE
    except BrokenPipeError:  # output piped into `head` and the like
        sys.stderr.close()
        return 0
    except Exception:  # noqa: BLE001 - a bug: say so, with its traceback, and keep exit 1 for --check
        traceback.print_exc()
        print("error: internal error (a bug in pantilt-mj; the traceback is above); nothing already "
              "written was replaced", file=sys.stderr)
        return EXIT_INTERNAL

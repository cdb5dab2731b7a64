"""What the catalog's renderers share: a fenced block, a paired ratio's cell (numbers: ``sweep.report.fmt_num``)."""

from __future__ import annotations

from ..analysis.stats import Interval

__all__ = ["fenced", "ratio_cell"]


def fenced(text: str) -> str:
    """``text`` in a plain code fence (a command's printed output, quoted as it prints)."""
    return f"```\n{text.rstrip()}\n```"


def ratio_cell(iv: Interval) -> str:
    """A paired ratio with its 95 % interval to two decimals, ``ratio (n N)`` when n is too small for one."""
    return f"{iv.ratio:.2f} [{iv.lo:.2f}, {iv.hi:.2f}]" if iv.lo is not None else f"{iv.ratio:.2f} (n {iv.n})"

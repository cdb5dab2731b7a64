"""The command line: parses, dispatches and prints; the top layer.
"""

from .app import main

__all__ = ["main"]

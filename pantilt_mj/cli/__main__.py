"""``python -m pantilt_mj.cli``: the command line."""

from .app import main

raise SystemExit(main())

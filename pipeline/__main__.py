"""``python -m pipeline``: see :mod:`pipeline.cli`."""

import sys

try:  # Ctrl-C while Python imports the command line: no traceback, nothing written yet
    from .cli import main
except KeyboardInterrupt:
    print("interrupted during start-up: nothing was written", file=sys.stderr)
    raise SystemExit(130) from None

raise SystemExit(main())

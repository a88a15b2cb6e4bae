"""``python -m pipeline``: see :mod:`pipeline.cli`.

SIGINT and SIGTERM raise from here on (:mod:`pipeline.interrupts`), before the command line and
its heavy imports; the package's ``__init__`` held them back until here (``_early_signals``: one
that came then is one line now): a signal at any moment of start-up is one line and exit 130 or 143.  Rerun's
own log lines are off unless ``RUST_LOG`` asks for them: every failure they would describe is
reported by the pipeline in one line (the viewer, a separate program, gets the caller's
environment back).
"""

import os
import sys

from . import _early_signals, interrupts

interrupts.install()
if _early_signals:  # a signal while Python loaded the package (its __init__ held it)
    print("interrupted during start-up: nothing was written", file=sys.stderr)
    raise SystemExit(143 if _early_signals[-1] == interrupts.signal.SIGTERM else 130)
if "RUST_LOG" not in os.environ:
    os.environ["RUST_LOG"] = "off"
    os.environ["PIPELINE_RUST_LOG_OFF"] = "1"  # for the viewer: not the user's own setting

try:
    from .cli import main
except KeyboardInterrupt as err:  # while Python imports the command line: nothing written yet
    print("interrupted during start-up: nothing was written", file=sys.stderr)
    raise SystemExit(interrupts.exit_code(err)) from None
except ImportError:
    if interrupts.received() is None:
        raise
    print("interrupted during start-up: nothing was written", file=sys.stderr)
    raise SystemExit(interrupts.exit_code()) from None

raise SystemExit(interrupts.run_main(main))

"""What a signal during the interpreter's own start-up leaves on stderr, before any line of this
package runs: the tests that send signals at start-up tell it from the package's own output."""

from __future__ import annotations

import re

from tests.support.runs import ROOT

#: CPython's own fatal error while it initialises (``init_sys_streams``, ``init_import_site``):
#: a SIGINT there ends the process before any of its Python code runs.
FATAL_AT_INIT = "Fatal Python error: init_"

# site.addpackage's report of a .pth line that raised: the line, the traceback indented by two
# spaces (its blank lines too), a blank line, "Remainder of file ignored".
_SITE_REPORT = re.compile(r"Error processing line \d+ of [^\n]*\.pth:\n\n((?:  [^\n]*\n)*)"
                          r"\nRemainder of file ignored\n")


def site_swallowed(err: str) -> tuple[bool, str]:
    """Whether site.py swallowed a KeyboardInterrupt, and ``err`` without its report.

    site.py reports and passes over what a ``.pth`` line raises (``except Exception``). A
    KeyboardInterrupt is no Exception, but one raised inside ``__set_name__`` while an import of
    that line makes a class reaches site.py as the RuntimeError that wraps it (seen in CI:
    setuptools' editable finder imports pathlib, which imports ipaddress). The interpreter then
    goes on as if no signal had come, and the command runs as usual."""
    m = _SITE_REPORT.match(err)
    if m is None or "KeyboardInterrupt" not in map(str.strip, m.group(1).splitlines()):
        return False, err
    return True, err[m.end():]


def handlers_line() -> int:
    """The line of ``pipeline/__init__.py`` that sets its signal handlers."""
    lines = (ROOT / "pipeline" / "__init__.py").read_text().splitlines()
    return next(i for i, line in enumerate(lines, 1) if line.rstrip().endswith("# handlers set"))


def before_the_package(err: str) -> bool:
    """A KeyboardInterrupt raised before the package's ``__init__`` set its handlers (its first
    statements: ``pipeline._early_signals``): while runpy was still finding and loading it (every
    frame the interpreter's own, frozen), or in the few bytecodes of ``__init__`` before its
    handlers line."""
    lines = err.strip().splitlines()
    frames = [line.strip() for line in lines if line.lstrip().startswith("File ")]
    init = str(ROOT / "pipeline" / "__init__.py")

    def interpreter_or_first_lines(frame: str) -> bool:
        if frame.startswith('File "<frozen '):
            return True
        head = f'File "{init}", line '
        return frame.startswith(head) and int(frame[len(head):].split(",")[0]) <= handlers_line()

    return (lines[:1] == ["Traceback (most recent call last):"] and lines[-1] == "KeyboardInterrupt"
            and bool(frames) and all(map(interpreter_or_first_lines, frames)))

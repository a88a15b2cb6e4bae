"""Ctrl-C and SIGTERM as exceptions from the first line of ``python -m pipeline`` on, never lost.

:func:`install` is called by ``pipeline/__main__.py`` before anything heavy is imported, so a
signal at any moment of start-up is :class:`KeyboardInterrupt` (SIGINT, exit 130) or
:class:`pipeline.errors.Terminated` (SIGTERM, exit 143), one line.  Each signal is also
remembered, because an exception raised inside library code can be swallowed there (an
extension module being imported turns it into an ``ImportError``, which optional-import
fallbacks catch: one Ctrl-C in 13 was lost that way).  :func:`check` raises a remembered signal
again: the runner calls it as each chunk finishes and before a run is marked complete, so a run
interrupted before its end never exits 0.  :func:`deferred` holds signals back while the
manifest is written (a half-finished bookkeeping step would leave it ``running``).
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading

from .errors import Terminated

__all__ = ["install", "run_main", "installed", "received", "clear", "check",
           "exit_code", "deferred"]

_SIGNALS = (signal.SIGINT, signal.SIGTERM)
#: The signals received since :func:`clear`, in order.
_received: list[int] = []


def _raise(signum: int):
    if signum == signal.SIGTERM:
        raise Terminated("terminated (SIGTERM)")
    raise KeyboardInterrupt


def _handler(signum, frame):
    _received.append(signum)
    if not (_closing or _deferring[0]):
        _raise(signum)


#: Set when the command has returned: a signal then is remembered only (the process is ending).
_closing: list[bool] = []


def install() -> bool:
    """Make SIGINT and SIGTERM raise (and be remembered) in this process; False off the main
    thread, where Python lets no handler be set (the caller's handling then stays)."""
    if threading.current_thread() is not threading.main_thread():
        return False
    for s in _SIGNALS:
        signal.signal(s, _handler)
    if sys.unraisablehook is not _unraisable:
        _default_unraisable.append(sys.unraisablehook)
        sys.unraisablehook = _unraisable
    if not _fork_hook:
        os.register_at_fork(after_in_child=_in_child)
        _fork_hook.append(True)
    return True


_fork_hook: list[bool] = []
_default_unraisable: list = []


def _unraisable(info) -> None:
    """An interrupt raised where Python cannot propagate it (a weakref or GC callback, say
    importlib's module-lock callback) is not printed as "Exception ignored": it is remembered,
    and :func:`check` raises it again; anything else goes to the previous hook."""
    if isinstance(info.exc_value, KeyboardInterrupt | Terminated) and _received:
        return
    _default_unraisable[-1](info)


def _in_child() -> None:
    """A forked child (a pool worker, before its initializer) does not raise on a signal: it
    is the parent's to handle, and the child ends by it (a worker is terminated that way)."""
    if installed():
        for s in _SIGNALS:
            signal.signal(s, signal.SIG_DFL)
    _deferring[0] = 0  # forked inside deferred()
    _received.clear()


def installed() -> bool:
    """Whether this module's handler is the SIGINT and SIGTERM handler."""
    return all(signal.getsignal(s) is _handler for s in _SIGNALS)


def received() -> int | None:
    """The last signal received since :func:`clear` (None if none)."""
    return _received[-1] if _received else None


def clear() -> None:
    _received.clear()


def check() -> None:
    """Raise the interrupt of a signal received since :func:`clear`: a signal whose exception
    library code swallowed is not lost (an interrupt that propagated never gets here)."""
    signum = received()
    if signum is not None:
        _raise(signum)


def exit_code(err: BaseException | None = None) -> int:
    """143 for SIGTERM, 130 for Ctrl-C (of ``err``, else of the last signal received)."""
    if err is not None:
        return 143 if isinstance(err, Terminated) else 130
    return 143 if received() == signal.SIGTERM else 130


#: Depth of :func:`deferred` blocks in the main thread.
_deferring: list[int] = [0]


@contextlib.contextmanager
def deferred():
    """Hold SIGINT and SIGTERM back while the block runs (a manifest being written, worker
    processes being forked: an exception raised in Python's at-fork hooks is printed and
    dropped): a signal that comes meanwhile is remembered, and raised when the block ends.
    (Not a signal mask: the kernel would deliver the signal to another thread, and Python
    would still run the handler in this one.)"""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    start = len(_received)
    _deferring[0] += 1
    try:
        yield
    finally:
        _deferring[0] -= 1
    if not _deferring[0] and len(_received) > start and not _closing:
        _raise(_received[-1])


def run_main(main) -> int:
    """``main()``'s exit code; a signal that comes once it has returned is ignored (the command
    is done: the interpreter's teardown would otherwise die of it), never a traceback."""
    code = None
    try:
        try:
            code = main()
        finally:
            _closing.append(True)
            for s in _SIGNALS:  # ignored from here on (not reset to the default at teardown)
                signal.signal(s, signal.SIG_IGN)
    except KeyboardInterrupt as err:
        if code is None:
            print("interrupted", file=sys.stderr)
            code = exit_code(err)
    if received() is not None:
        # Interrupted: end here with the code.  CPython ends a process whose KeyboardInterrupt
        # it once saw escape (in an extension module's start-up, say) by killing itself with
        # SIGINT at exit, whatever the exit code (seen: -2 instead of 130, 1 run in 15).
        with contextlib.suppress(Exception):
            sys.stdout.flush()
            sys.stderr.flush()
        os._exit(code)
    return code

"""A process that has imported what ``python -m pipeline`` imports and forks one child per CLI
call of the tests (:func:`tests.support.runs.run_cli`): each child is ``python -m pipeline
ARGS`` in a process of its own (its exit code, stdout and stderr, its own workers and
signals) without the interpreter's start, the imports and the kernels' load from numba's
cache: ~1.5 s of CPU a call on this machine, and ~0.7 s more in each of the 87 that run
cases (181 calls in the suite).

Run as ``python -m tests.support.zygote``.  A request is one JSON line on stdin (``argv``,
``env`` set in the child, ``out`` and ``err``: files for its stdout and stderr, ``timeout`` in
seconds); the answer is one JSON line on stdout: ``{"code": <exit code, -N for signal N>}`` or
``{"timeout": true}`` (the child was killed).  The start-up itself (signals while the
interpreter loads, the imports) is tested with real interpreters (tests/run/test_reliability.py,
tests/e2e/test_cli.py, tests/e2e/test_packaging.py).
"""

from __future__ import annotations

import atexit
import contextlib
import importlib
import io
import json
import os
import runpy
import signal
import sys
import threading
import time

#: As ``pipeline/__main__.py`` sets them before its imports (Rerun reads them when it loads).
if "RUST_LOG" not in os.environ:
    os.environ["RUST_LOG"] = "off"
    os.environ["PIPELINE_RUST_LOG_OFF"] = "1"


def _preload() -> None:
    """The commands' modules, and the compiled kernels loaded from numba's cache (compiled
    there first if it has none) as a run loads them before it forks its workers: ~0.7 s of
    CPU in each child that runs cases, which otherwise imports numba and loads them itself."""
    from pipeline.cli import COMMAND_MODULES

    for modules in COMMAND_MODULES.values():
        for module in modules:
            importlib.import_module(module)
    from pipeline.core import kernels

    kernels.warm_up()


def _child(request: dict) -> None:
    """Become ``python -m pipeline ARGV``: the streams on the request's files, its environment,
    the package's ``__main__``; then end as the interpreter does (threads joined, ``atexit``)."""
    os.setpgid(0, 0)  # a group of its own: at a timeout it is killed with its workers
    for fd, path, flags in ((0, os.devnull, os.O_RDONLY),
                            (1, request["out"], os.O_WRONLY | os.O_CREAT | os.O_TRUNC),
                            (2, request["err"], os.O_WRONLY | os.O_CREAT | os.O_TRUNC)):
        new = os.open(path, flags, 0o644)
        os.dup2(new, fd)
        os.close(new)
    sys.stdin = io.TextIOWrapper(io.FileIO(0, "r", closefd=False))
    sys.stdout = io.TextIOWrapper(io.FileIO(1, "w", closefd=False), write_through=True)
    sys.stderr = io.TextIOWrapper(io.FileIO(2, "w", closefd=False), write_through=True,
                                  errors="backslashreplace")
    os.environ.update(request["env"])
    sys.argv = ["-m", *request["argv"]]
    code = 1
    try:
        runpy.run_module("pipeline", run_name="__main__", alter_sys=True)
        code = 0
    except SystemExit as err:
        code = err.code if isinstance(err.code, int) else (0 if err.code is None else 1)
        if not isinstance(err.code, int | None):
            print(err.code, file=sys.stderr)
    except BaseException:  # noqa: BLE001 (as the interpreter: the traceback, exit 1)
        import traceback

        traceback.print_exc()
    try:
        threading._shutdown()
        atexit._run_exitfuncs()
        sys.stdout.flush()
        sys.stderr.flush()
    finally:
        os._exit(code)


def _wait(pid: int, timeout: float) -> dict:
    deadline = time.monotonic() + timeout
    while True:
        done, status = os.waitpid(pid, os.WNOHANG)
        if done:
            return {"code": os.waitstatus_to_exitcode(status)}
        if time.monotonic() > deadline:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(pid, signal.SIGKILL)
            os.waitpid(pid, 0)
            return {"timeout": True}
        time.sleep(0.005)


def main() -> None:
    _preload()
    print(json.dumps({"ready": True}), flush=True)
    for line in sys.stdin:
        request = json.loads(line)
        pid = os.fork()
        if pid == 0:
            try:
                _child(request)
            finally:  # never back into this loop, whatever failed before the command ran
                os._exit(1)
        print(json.dumps(_wait(pid, request["timeout"])), flush=True)


if __name__ == "__main__":
    main()

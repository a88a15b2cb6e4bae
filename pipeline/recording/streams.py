"""One reused Rerun stream per process and thread, switched from file to file.

rerun-sdk 0.41 does not free a closed ``RecordingStream`` (rerun issue #2116), and
``rec.save(path, default_blueprint=bp)`` creates one more (blueprint) stream per call: measured
200 open/log/close cycles in one process, +4 OS threads and +1.3 to 2.4 MB RSS per file.  This
module therefore keeps ONE data stream and ONE blueprint stream per process and thread (created
lazily in the worker, never inherited across ``fork``: the cache is keyed by pid) and only
switches their file sink per file; each file is still complete (footer) when :func:`write_rrd`
returns, so workers may leave through ``os._exit``.  Threads and RSS then stay flat.

The blueprint stream goes through rerun internals (``rerun_bindings``; rerun-sdk pinned at
0.41.0); with another rerun-sdk the public, leaking ``save`` is used instead.
"""

from __future__ import annotations

import os
import threading
from collections.abc import Callable
from pathlib import Path

import rerun as rr
import rerun.blueprint as rrb

from ..rundir import atomic_write_with
from .blueprint import default_blueprint
from .entities import APP_ID

__all__ = ["write_rrd", "FLUSH_TIMEOUT", "FOOTER"]

#: Seconds a recording file's sink may take to open (header and blueprint) and, separately, to
#: flush and close, before its chunk fails: on a full disk a worker waited there forever (in
#: Rerun's switch of file sink).  ``PIPELINE_RECORDING_TIMEOUT`` sets another bound.
FLUSH_TIMEOUT = 120.0
#: How a complete ``.rrd`` (rerun-sdk 0.41, footer written) ends, but for its last 4 bytes.
FOOTER = b"RRF2FOOT"

try:  # rerun internals (rerun-sdk pinned at 0.41.0); without them the public save is used
    from rerun_bindings import rerun_bindings as _bindings
except ImportError:  # pragma: no cover - other rerun-sdk
    _bindings = None


class _Streams:
    """One data stream and one blueprint stream, reused for every file of this thread."""

    def __init__(self, recording_id: str) -> None:
        self.pid = os.getpid()
        self.recording_id = recording_id
        self.rec = rr.RecordingStream(APP_ID, recording_id=recording_id)
        self.blueprints: dict[bool | tuple, rrb.Blueprint] = {}
        self.bp_stream: rr.RecordingStream | None = None

    def _blueprint_storage(self, robot: bool | tuple[str, ...]) -> object | None:
        """A fresh in-memory blueprint for one file, from the reused blueprint stream (the
        robot tabs with ``robot``: True, or its joints, a view each).

        Returns None if this rerun-sdk lacks the internals used (then the public, leaking
        ``rec.save(path, default_blueprint=...)`` is used).
        """
        if _bindings is None:  # pragma: no cover - other rerun-sdk
            return None
        try:
            if self.bp_stream is None:
                native = _bindings.new_blueprint(
                    application_id=APP_ID,
                    make_default=False,
                    make_thread_default=False,
                    default_enabled=True,
                )
                self.bp_stream = rr.RecordingStream._from_native(native)
                self.bp_stream.set_time("blueprint", sequence=0)
            if robot not in self.blueprints:
                self.blueprints[robot] = default_blueprint(robot=robot)
            storage = self.bp_stream.memory_recording().storage
            self.blueprints[robot]._log_to_stream(self.bp_stream)
            return storage
        except (AttributeError, TypeError):  # pragma: no cover - other rerun-sdk
            return None

    def attach(self, path: Path, blueprint: bool, robot: bool | tuple[str, ...] = False) -> None:
        """Send everything logged from now on to ``path`` (with the blueprint if asked).  The
        blueprint is logged in this thread (Rerun's times are per thread); the switch of file
        sink is waited for at most :func:`_timeout` seconds (:func:`_bounded`)."""
        if blueprint:
            storage = self._blueprint_storage(robot)
            if storage is not None:
                _bounded(lambda: _bindings.save(
                    path=str(path),
                    default_blueprint=storage,
                    recording=self.rec.to_native(),
                    write_footer=True,
                ))
                return
            bp = default_blueprint(robot=robot)  # pragma: no cover
            _bounded(lambda: self.rec.save(path, default_blueprint=bp))  # pragma: no cover
        else:
            _bounded(lambda: self.rec.save(path))

    def close(self) -> None:
        """Flush and finalize the file sink (footer written, file closed), waiting at most
        :func:`_timeout` seconds; RuntimeError when Rerun's file writer failed, TimeoutError
        when it did not answer."""
        _bounded(lambda: (self.rec.flush(timeout_sec=_timeout()), self.rec.disconnect()))


_local = threading.local()
_inherited: list[object] = []  # streams inherited through fork: kept, never used nor destroyed


def _streams(recording_id: str) -> _Streams:
    current: _Streams | None = getattr(_local, "streams", None)
    if current is not None and current.pid != os.getpid():
        _inherited.append(current)  # a parent's stream: unusable in this child (fork)
        current = None
    if current is None or current.recording_id != recording_id:
        current = _Streams(recording_id)
        _local.streams = current
    return current


def write_rrd(
    path: str | os.PathLike[str],
    recording_id: str,
    blueprint: bool,
    send: Callable[[rr.RecordingStream], None],
    *,
    robot: bool | tuple[str, ...] = False,
) -> Path:
    """Write a complete ``.rrd`` atomically: ``send(rec)`` logs to this thread's stream.

    The file is the stream's sink from a temporary name until ``send`` returns, then closed
    (footer written), synced and renamed to ``path``; if anything raises, nothing is left.
    ``blueprint`` embeds :func:`default_blueprint` as the file's default blueprint (with the
    robot tabs if ``robot``: True, or the joints, a view each).
    """
    path = Path(path)
    if path.suffix != ".rrd":
        raise ValueError(f"recording path must end in .rrd, got {str(path)!r}")
    path.parent.mkdir(parents=True, exist_ok=True)
    streams = _streams(str(recording_id))

    def sink(call: Callable[[], None], tmp: Path) -> None:
        try:
            call()
        except (RuntimeError, TimeoutError) as err:  # Rerun's file writer failed, or hung
            _discard(streams)  # a stream whose sink failed blocks its next switch of sink
            raise _unwritten(path, tmp, str(err)) from None

    def write(tmp: Path) -> None:
        sink(lambda: streams.attach(tmp, blueprint, robot), tmp)
        try:
            send(streams.rec)
        finally:
            sink(streams.close, tmp)
        if not _has_footer(tmp):
            _discard(streams)
            raise _unwritten(path, tmp, "the file has no footer")

    return atomic_write_with(path, write)


def _timeout() -> float:
    try:
        return float(os.environ.get("PIPELINE_RECORDING_TIMEOUT", FLUSH_TIMEOUT))
    except ValueError:
        return FLUSH_TIMEOUT


def _bounded(call: Callable[[], None]) -> None:
    """``call()`` in a helper thread, waited for at most :func:`_timeout` seconds (Rerun's sink
    calls can block without end on a full disk); its exception is raised here, TimeoutError
    when it does not return (the thread is left behind, its stream discarded)."""
    box: list[BaseException | None] = []

    def run() -> None:
        try:
            call()
            box.append(None)
        except BaseException as err:  # handed to the caller's thread
            box.append(err)

    thread = threading.Thread(target=run, daemon=True, name="rrd-sink")
    thread.start()
    thread.join(_timeout())
    if not box:
        raise TimeoutError(f"no answer from Rerun's file writer in {_timeout():g} s")
    if box[0] is not None:
        raise box[0]


def _has_footer(path: Path) -> bool:
    try:
        with open(path, "rb") as f:
            f.seek(-(len(FOOTER) + 4), os.SEEK_END)
            return f.read(len(FOOTER)) == FOOTER
    except OSError:
        return False


def _unwritten(path: Path, tmp: Path, rerun_reason: str) -> OSError:
    """The error of a recording Rerun could not write: the operating system's reason, found by
    writing to the same file system ourselves (Rerun's exception does not carry it; a full disk
    or a quota give ENOSPC or EDQUOT, a file size limit EFBIG), else Rerun's own words."""
    try:
        with open(tmp, "ab") as f:
            f.write(b"\0" * (1 << 20))
            f.flush()
            os.fsync(f.fileno())
    except OSError as err:
        if err.errno:
            return OSError(err.errno, f"cannot write {path}: {os.strerror(err.errno)}")
    return OSError(f"cannot write {path}: Rerun: {rerun_reason}")


def _discard(streams: _Streams) -> None:
    """Drop this thread's streams (a new pair is made for the next file); kept referenced,
    never destroyed: destroying a stream whose sink failed may wait on it."""
    _inherited.append(streams)
    if getattr(_local, "streams", None) is streams:
        _local.streams = None

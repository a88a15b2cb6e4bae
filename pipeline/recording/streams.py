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

__all__ = ["write_rrd"]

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
        self.blueprints: dict[bool, rrb.Blueprint] = {}
        self.bp_stream: rr.RecordingStream | None = None

    def _blueprint_storage(self, robot: bool) -> object | None:
        """A fresh in-memory blueprint for one file, from the reused blueprint stream (the
        robot tabs with ``robot``).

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

    def attach(self, path: Path, blueprint: bool, robot: bool = False) -> None:
        """Send everything logged from now on to ``path`` (with the blueprint if asked)."""
        if blueprint:
            storage = self._blueprint_storage(robot)
            if storage is not None:
                _bindings.save(
                    path=str(path),
                    default_blueprint=storage,
                    recording=self.rec.to_native(),
                    write_footer=True,
                )
                return
            self.rec.save(path, default_blueprint=default_blueprint(robot=robot))  # pragma: no cover
        else:
            self.rec.save(path)

    def close(self) -> None:
        """Flush and finalize the file sink (footer written, file closed)."""
        self.rec.flush()
        self.rec.disconnect()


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
    robot: bool = False,
) -> Path:
    """Write a complete ``.rrd`` atomically: ``send(rec)`` logs to this thread's stream.

    The file is the stream's sink from a temporary name until ``send`` returns, then closed
    (footer written), synced and renamed to ``path``; if anything raises, nothing is left.
    ``blueprint`` embeds :func:`default_blueprint` as the file's default blueprint (with the
    robot tabs if ``robot``).
    """
    path = Path(path)
    if path.suffix != ".rrd":
        raise ValueError(f"recording path must end in .rrd, got {str(path)!r}")
    path.parent.mkdir(parents=True, exist_ok=True)
    streams = _streams(str(recording_id))

    def write(tmp: Path) -> None:
        streams.attach(tmp, blueprint, robot)
        try:
            send(streams.rec)
        finally:
            streams.close()

    return atomic_write_with(path, write)

"""Opening recordings in the Rerun viewer: native, or the web viewer on a machine without display."""

from __future__ import annotations

import contextlib
import errno
import os
import signal
import socket
import subprocess
import threading
import time
from urllib.parse import quote

import rerun as rr

from ..errors import RecordingError
from .executable import rerun_cli
from .read import Paths, rrd_files, rrd_reader

__all__ = ["viewer_command", "web_viewer_url", "grpc_url", "open_viewer", "serve_files",
           "send_to_viewer", "free_ports", "busy_ports"]

#: Seconds a web viewer's gRPC server gets to start listening before :func:`open_viewer` gives up.
SERVER_START = 60.0
#: Time :func:`send_to_viewer` waits for a viewer to take the files: this many seconds plus the
#: files' size at this many bytes per second (loopback moves far more).
SEND_BASE, SEND_RATE = 30.0, 20e6


def viewer_command(
    paths: Paths,
    *,
    web: bool = False,
    bind: str = "127.0.0.1",
    web_viewer_port: int | None = None,
    grpc_port: int | None = None,
) -> list[str]:
    """The command line that opens the files in the Rerun viewer.

    Parameters
    ----------
    paths : path or iterable of paths
        ``.rrd`` files (the viewer pools files with the same recording id).
    web : bool, optional
        Serve the web viewer over HTTP instead of opening the native viewer (machines without
        a display): adds ``--serve-web --bind BIND`` and the ports given.
    bind : str, optional
        Address to bind with ``web`` (default ``127.0.0.1``).
    web_viewer_port, grpc_port : int, optional
        Ports of the web viewer (HTTP, default 9090) and of the gRPC server (default 9876).

    Returns
    -------
    list of str
        ``[rerun, a.rrd, b.rrd, ...]`` (plus the web options).
    """
    if isinstance(paths, str | os.PathLike):
        paths = [paths]
    cmd = [rerun_cli(), *(str(p) for p in paths)]
    if web:
        cmd += ["--serve-web", "--bind", bind]
        if web_viewer_port is not None:
            cmd += ["--web-viewer-port", str(int(web_viewer_port))]
        if grpc_port is not None:
            cmd += ["--port", str(int(grpc_port))]
    return cmd


def free_ports(count: int = 2, host: str = "127.0.0.1") -> list[int]:
    """``count`` distinct TCP ports free on ``host`` now, chosen by the OS: a web viewer next to
    another one (whose default ports 9090 and 9876 are taken).  Another process may bind one
    before the viewer does; the viewer then says so and exits."""
    socks: list[socket.socket] = []
    try:
        for _ in range(count):
            s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
            socks.append(s)
            s.bind((host, 0))
        return [s.getsockname()[1] for s in socks]
    finally:
        for s in socks:
            s.close()


def busy_ports(ports, host: str = "127.0.0.1") -> list[int]:
    """The ones of ``ports`` that a server cannot bind on ``host`` now (another process listens
    there): a port given for the web viewer is checked before the viewer starts, whose own
    error would come after the URL was printed.  ``SO_REUSEADDR`` as the viewer's server sets
    it, so a port only left in TIME_WAIT counts as free."""
    busy = []
    for port in ports:
        with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
            s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            try:
                s.bind((host, int(port)))
            except OSError as exc:  # any other error is the host's (not this machine's, bad)
                if exc.errno not in (errno.EADDRINUSE, errno.EACCES):
                    raise
                busy.append(int(port))
    return busy


def web_viewer_url(web_viewer_port: int = 9090, grpc_port: int = 9876, host: str = "127.0.0.1") -> str:
    """URL of the web viewer started by ``viewer_command(..., web=True)``.

    Parameters
    ----------
    web_viewer_port, grpc_port : int, optional
        The ports given to :func:`viewer_command`.
    host : str, optional
        Host to reach the server at.

    Returns
    -------
    str
        ``http://HOST:PORT/?url=rerun%2Bhttp%3A%2F%2FHOST%3AGRPC%2Fproxy``.
    """
    data = quote(grpc_url(grpc_port, host), safe="")
    return f"http://{host}:{web_viewer_port}/?url={data}"


def grpc_url(grpc_port: int = 9876, host: str = "127.0.0.1") -> str:
    """URL of a viewer's gRPC proxy (``rerun+http://HOST:PORT/proxy``), where SDKs send data."""
    return f"rerun+http://{host}:{int(grpc_port)}/proxy"


def send_to_viewer(paths: Paths, url: str, server: subprocess.Popen | None = None) -> None:
    """Send what the files hold to a running viewer's gRPC proxy at ``url``, and return once it
    was sent.  ``server``, the viewer's process where it is ours, ends the wait as soon as it
    exits: a server can exit just after its gRPC port listened (a web port it cannot take), and
    the send would otherwise wait out its connection attempts and its budget.

    Each recording store goes under its own application and recording id (the files of one
    recording pool, as in a viewer that opens them), then, per application, the last blueprint
    store of the files in their order (a layout ``.rbl`` given after the recordings wins),
    made its active and default blueprint.

    Why: a web viewer started with the files (``rerun a.rrd --serve-web``) keeps one core busy
    for as long as it runs (rerun-sdk 0.41, with no viewer connected too); one started without
    files and sent them stays idle. Chunks are sent as read (``send_properties=False``: the
    files' own properties, not new ones).
    """
    files = rrd_files(paths)
    if server is None:
        _send(files, url)
        return
    failed: list[BaseException] = []

    def send() -> None:
        try:
            _send(files, url)
        except BaseException as exc:  # noqa: BLE001 (raised again in the caller's thread)
            failed.append(exc)

    # the bindings release the GIL while they connect and flush: this thread watches the server
    worker = threading.Thread(target=send, name="send-to-viewer", daemon=True)
    worker.start()
    while worker.is_alive():
        worker.join(0.05)
        if worker.is_alive() and server.poll() is not None:
            raise RecordingError(_exited(server))
    if failed:
        raise failed[0]


def _send(files: list, url: str) -> None:
    """:func:`send_to_viewer`'s work, in whichever thread runs it."""
    readers = [rrd_reader(f) for f in files]
    streams: dict[tuple[str, str], rr.RecordingStream] = {}
    layouts = {}
    sent = False
    try:
        for reader in readers:
            for entry in reader.recordings():
                key = (entry.application_id, entry.recording_id)
                if key not in streams:
                    streams[key] = rr.RecordingStream(entry.application_id,
                                                      recording_id=entry.recording_id,
                                                      send_properties=False)
                    streams[key].connect_grpc(url)
                streams[key].send_chunks(reader.stream(store=entry))
            layouts.update({entry.application_id: (reader, entry) for entry in reader.blueprints()})
        for application_id, (reader, entry) in layouts.items():
            streams[application_id, entry.recording_id] = _send_blueprint(
                application_id, reader.stream(store=entry), url)
        budget = SEND_BASE + sum(f.stat().st_size for f in files) / SEND_RATE
        for rec in streams.values():  # every chunk sent before the viewer is handed over
            try:
                rec.flush(timeout_sec=budget)
            except Exception as exc:  # noqa: BLE001 (the bindings raise their own kinds)
                raise RecordingError(f"the viewer at {url} did not take the recordings in "
                                     f"{budget:.0f} s: {exc}") from None
        sent = True
    finally:
        for rec in streams.values() if sent else ():  # after a failure: disconnect would block
            rec.disconnect()


def _exited(server: subprocess.Popen) -> str:
    return f"the web viewer exited (code {server.returncode}) before it had the recordings"


def _send_blueprint(application_id: str, chunks, url: str) -> rr.RecordingStream:
    """A blueprint stream of ``chunks`` (a file's blueprint store) connected to ``url``, made
    the application's active and default blueprint. The SDK's public ``send_blueprint`` takes a
    Blueprint object, not the chunks a file holds: this is what it does with one, through the
    same two bindings (rerun-sdk is pinned)."""
    import rerun_bindings as bindings

    stream = rr.RecordingStream._from_native(bindings.new_blueprint(
        application_id=application_id, make_default=False, make_thread_default=False,
        default_enabled=True))
    stream.send_chunks(chunks)
    bindings.connect_grpc_blueprint(url, True, True, stream.to_native())
    return stream


def _wait_for_server(proc: subprocess.Popen, port: int, timeout: float, host: str) -> None:
    """Until ``port`` accepts on ``host``; RecordingError if the server exits or the time runs
    out first."""
    deadline = time.monotonic() + timeout
    while True:
        if proc.poll() is not None:
            raise RecordingError(_exited(proc))
        try:
            socket.create_connection((host, port), timeout=0.5).close()
            return
        except OSError:
            if time.monotonic() > deadline:
                raise RecordingError(f"the web viewer's gRPC port {port} was not listening "
                                     f"after {timeout:.0f} s") from None
            time.sleep(0.05)


def open_viewer(
    paths: Paths,
    web: bool = False,
    **options: object,
) -> subprocess.Popen[bytes]:
    """Open the files in the Rerun viewer, without waiting for it.

    Parameters
    ----------
    paths : path or iterable of paths
        ``.rrd`` files (and ``.rbl`` layouts).
    web : bool, optional
        Serve the web viewer (``--serve-web``) instead of the native one: the server starts
        without files and is sent them (:func:`send_to_viewer`), which keeps it idle; returns
        once they were sent.
    **options
        ``bind``, ``web_viewer_port``, ``grpc_port``: see :func:`viewer_command`.

    Returns
    -------
    subprocess.Popen
        The viewer process, in a new session: stop it with
        ``os.killpg(proc.pid, signal.SIGTERM)``.

    Raises
    ------
    RecordingError
        A file is missing or unreadable, or the web viewer did not start (then it is stopped).
    """
    files = rrd_files(paths)
    if not web:
        return subprocess.Popen(viewer_command(files, **options), start_new_session=True)  # type: ignore[arg-type]
    grpc_port = int(options.get("grpc_port") or 9876)  # type: ignore[call-overload]
    ports = {"web_viewer_port": int(options.get("web_viewer_port") or 9090),  # type: ignore[call-overload]
             "grpc_port": grpc_port}
    bind = str(options.get("bind") or "127.0.0.1")
    host = "127.0.0.1" if bind in ("0.0.0.0", "::") else bind  # every address: loopback too
    for name, port in ports.items():  # else the files would go to whatever listens there
        try:
            taken = busy_ports([port], host)
        except OSError as exc:
            raise RecordingError(f"bind={bind!r}: cannot serve there ({exc.strerror or exc})") from None
        if taken:
            raise RecordingError(f"{name}={port}: the port is in use on {host} (another "
                                 "viewer?): give a free one (free_ports())")
    proc = subprocess.Popen(viewer_command([], web=True, **options),  # type: ignore[arg-type]
                            start_new_session=True)
    try:
        serve_files(proc, files, grpc_port, host=host)
    except BaseException:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
        raise
    return proc


def serve_files(proc: subprocess.Popen, paths: Paths, grpc_port: int,
                timeout: float = SERVER_START, host: str = "127.0.0.1") -> None:
    """Wait for the web viewer ``proc`` (started by ``viewer_command([], web=True, ...)``) to
    listen on ``host:grpc_port``, then send it the files (:func:`send_to_viewer`)."""
    _wait_for_server(proc, grpc_port, timeout, host)
    send_to_viewer(paths, grpc_url(grpc_port, host), server=proc)

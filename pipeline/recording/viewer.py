"""Opening recordings in the Rerun viewer: native, or the web viewer on a machine without display."""

from __future__ import annotations

import os
import socket
import subprocess
from urllib.parse import quote

from .executable import rerun_cli
from .read import Paths, rrd_files

__all__ = ["viewer_command", "web_viewer_url", "open_viewer", "free_ports", "busy_ports"]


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
            except OSError:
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
    data = quote(f"rerun+http://{host}:{grpc_port}/proxy", safe="")
    return f"http://{host}:{web_viewer_port}/?url={data}"


def open_viewer(
    paths: Paths,
    web: bool = False,
    **options: object,
) -> subprocess.Popen[bytes]:
    """Open the files in the Rerun viewer, without waiting for it.

    Parameters
    ----------
    paths : path or iterable of paths
        ``.rrd`` files.
    web : bool, optional
        Serve the web viewer (``--serve-web``) instead of the native one.
    **options
        ``bind``, ``web_viewer_port``, ``grpc_port``: see :func:`viewer_command`.

    Returns
    -------
    subprocess.Popen
        The viewer process, in a new session: stop it with
        ``os.killpg(proc.pid, signal.SIGTERM)``.
    """
    files = rrd_files(paths)
    cmd = viewer_command(files, web=web, **options)  # type: ignore[arg-type]
    return subprocess.Popen(cmd, start_new_session=True)

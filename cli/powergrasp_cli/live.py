"""A live meshcat viewer bound to one address (loopback by default), run inside the ``powergrasp`` process.

meshcat's own server (``meshcat.Visualizer()`` starting ``meshcat-server``) makes its web server
listen on every interface (0.0.0.0 and [::]) while printing http://127.0.0.1:7000. Here meshcat's
:class:`~meshcat.servers.zmqserver.ZMQWebSocketBridge` runs in a thread of this process on sockets
bound beforehand to the host asked for (``--host``, default 127.0.0.1), and its command channel
(ZeroMQ) always on 127.0.0.1 with a free port; nothing else listens.
"""

from __future__ import annotations

import asyncio
import contextlib
import errno
import io
import socket
import threading
from typing import Any

from powergrasp.errors import InputError, excerpt

__all__ = ["DEFAULT_HOST", "DEFAULT_PORT", "LiveViewer", "is_loopback"]

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 7000
PORT_TRIES = 100
"""Without ``--port``: the first free port of DEFAULT_PORT .. DEFAULT_PORT + PORT_TRIES - 1."""


def is_loopback(address: str) -> bool:
    """``address`` (an IP address) is on the loopback interface (127.0.0.0/8, ::1, ::ffff:127.x)."""
    import ipaddress

    try:
        ip = ipaddress.ip_address(address.split("%")[0])
    except ValueError:
        return False
    mapped = getattr(ip, "ipv4_mapped", None)
    return bool(ip.is_loopback or (mapped is not None and mapped.is_loopback))


def _bind(host: str, port: int | None) -> list[socket.socket]:
    """Listening sockets on ``host`` (every address it resolves to) and one port; InputError otherwise."""
    from tornado.netutil import bind_sockets

    if not host.strip():
        raise InputError("must name an address (127.0.0.1, ::1, 0.0.0.0 for every interface, ...)", field="--host")
    ports = [port] if port is not None else list(range(DEFAULT_PORT, DEFAULT_PORT + PORT_TRIES))
    last: OSError | None = None
    for p in ports:
        try:
            return bind_sockets(p, address=host)
        except socket.gaierror as exc:
            raise InputError(f"cannot resolve {excerpt(host)}: {exc.strerror}", field="--host") from None
        except OSError as exc:
            if exc.errno == errno.EADDRNOTAVAIL:
                raise InputError(f"{excerpt(host)} is not an address of this machine", field="--host") from None
            if exc.errno in (errno.EACCES, errno.EPERM):
                raise InputError(f"no permission to listen on port {p}", field="--port",
                                 hint="use a port above 1023") from None
            if exc.errno != errno.EADDRINUSE or port is not None:
                reason = "already in use" if exc.errno == errno.EADDRINUSE else (exc.strerror or str(exc))
                raise InputError(f"cannot listen on port {p}: {reason}", field="--port",
                                 hint="choose another port, or 0 for any free port") from None
            last = exc
    raise InputError(f"ports {ports[0]}..{ports[-1]} are all in use ({last.strerror if last else ''})",
                     field="--port", hint="give a free port with --port, or 0 for any free port")


class LiveViewer:
    """meshcat's web server and command bridge on ``host:port``; :meth:`visualizer` talks to it.

    Use as a context manager: the server stops (and its sockets close) on exit.
    """

    def __init__(self, host: str = DEFAULT_HOST, port: int | None = None) -> None:
        self.host = host
        self._sockets = _bind(host, port)
        self.addresses: list[tuple[str, int]] = [s.getsockname()[:2] for s in self._sockets]
        self.port = self.addresses[0][1]
        self.zmq_url = ""
        self._loop: Any = None
        self._error: BaseException | None = None
        self._ready = threading.Event()
        self._thread = threading.Thread(target=self._run, name="meshcat-server", daemon=True)
        self._thread.start()
        self._ready.wait(30)
        if self._error is not None:
            self.close()
            raise self._error
        if not self.zmq_url:
            self.close()
            raise RuntimeError("the meshcat server did not start within 30 s")

    @property
    def url(self) -> str:
        """The address of the viewer page."""
        host = self.addresses[0][0]
        if host in ("0.0.0.0", "::"):
            host = socket.gethostname()
        return f"http://[{host}]:{self.port}/static/" if ":" in host else f"http://{host}:{self.port}/static/"

    def _run(self) -> None:
        try:
            asyncio.set_event_loop(asyncio.new_event_loop())
            import tornado.httpserver
            import tornado.ioloop
            import zmq
            from meshcat.servers.zmqserver import ZMQWebSocketBridge

            sockets = self._sockets

            class _Bridge(ZMQWebSocketBridge):
                def make_app(self) -> Any:
                    app = super().make_app()

                    def listen(port: int, address: str | None = None, **kwargs: Any) -> Any:
                        server = tornado.httpserver.HTTPServer(app, **kwargs)
                        server.add_sockets(sockets)  # bound to the asked host, never to every interface
                        return server

                    app.listen = listen
                    return app

            bridge = _Bridge(zmq_url="tcp://127.0.0.1:*", host=self.host, port=self.port)
            self._bridge = bridge
            self.zmq_url = bridge.zmq_socket.getsockopt(zmq.LAST_ENDPOINT).decode("ascii")
            self._loop = tornado.ioloop.IOLoop.current()
        except BaseException as exc:  # reported to the caller's thread
            self._error = exc
            self._ready.set()
            return
        self._ready.set()
        self._loop.start()
        with contextlib.suppress(Exception):
            bridge.zmq_stream.close()
            bridge.zmq_socket.close(linger=0)
        self._loop.close(all_fds=False)

    def visualizer(self) -> Any:
        """A ``meshcat.Visualizer`` connected to this server (meshcat's own "open the URL" print silenced)."""
        import meshcat
        from meshcat.visualizer import ViewerWindow

        with contextlib.redirect_stdout(io.StringIO()):
            window = ViewerWindow(zmq_url=self.zmq_url, start_server=False, server_args=[])
        self._window = window
        return meshcat.Visualizer(window=window)

    def close(self) -> None:
        """Stop the server thread and close every socket."""
        if self._loop is not None and self._thread.is_alive():
            self._loop.add_callback(self._loop.stop)
            self._thread.join(10)
        window = getattr(self, "_window", None)
        if window is not None:
            with contextlib.suppress(Exception):
                window.zmq_socket.close(linger=0)
        for s in self._sockets:
            with contextlib.suppress(OSError):
                s.close()

    def __enter__(self) -> LiveViewer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

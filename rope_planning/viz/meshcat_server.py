"""meshcat's server (zmq control socket + HTTP/websocket viewer) bound to a chosen interface.

meshcat 0.3's own ``meshcat-server`` binds its zmq socket to 127.0.0.1 but lets tornado listen for
HTTP and websockets on every interface (``app.listen(port)`` with no address), and has no option
to change that. This module runs meshcat's own `ZMQWebSocketBridge` with the web app listening on
`web_host` only (default 127.0.0.1); the zmq control socket, which accepts drawing commands from
anyone who can reach it, always stays on 127.0.0.1.

A web host other than a loopback address exposes the viewer to other machines: `exposure_warning`
is the one line the caller prints when the server starts.

`start_server(web_host)` runs it as a subprocess (in its own session, so Ctrl-C in a terminal
reaches only the parent, which then stops it) that also exits by itself as soon as its parent is
gone, so a killed viewer never leaves a server behind.
"""

from __future__ import annotations

import argparse
import ipaddress
import os
import socket
import subprocess
import sys
import tempfile
import warnings

LOOPBACK = "127.0.0.1"

with warnings.catch_warnings():  # meshcat's server module imports a deprecated pyzmq module
    warnings.simplefilter("ignore", DeprecationWarning)
    import tornado.ioloop
    import tornado.web
    from meshcat.servers.zmqserver import (
        VIEWER_HTML,
        VIEWER_ROOT,
        StaticFileHandlerNoCache,
        WebSocketHandler,
        ZMQWebSocketBridge,
    )


class _HostApplication(tornado.web.Application):
    """A tornado application whose `listen` binds one address instead of all interfaces."""

    def __init__(self, handlers: list, address: str) -> None:
        super().__init__(handlers)
        self.address = address

    def listen(self, port: int, address: str | None = None, **kwargs):  # `address` is ignored: fixed above
        return super().listen(port, address=self.address, **kwargs)


class HostBridge(ZMQWebSocketBridge):
    """meshcat's zmq <-> websocket bridge: zmq on 127.0.0.1, the web viewer on `web_host`."""

    def __init__(self, web_host: str = LOOPBACK) -> None:
        self.web_host = web_host
        super().__init__(host=LOOPBACK)  # `host` is where meshcat binds zmq (tcp://127.0.0.1:6000 and up)
        shown = f"[{web_host}]" if ":" in web_host else web_host
        self.web_url = f"http://{shown}:{self.fileserver_port}/static/"

    def make_app(self) -> tornado.web.Application:
        # The same routes as meshcat's own make_app, on an application bound to web_host.
        return _HostApplication([
            (r"/static/(.*)", StaticFileHandlerNoCache, {"path": VIEWER_ROOT, "default_filename": VIEWER_HTML}),
            (r"/", WebSocketHandler, {"bridge": self}),
        ], address=self.web_host)


def start_server(web_host: str = LOOPBACK, timeout_s: float = 30.0) -> tuple[subprocess.Popen, str, str]:
    """Start the server subprocess; return ``(process, zmq_url, web_url)`` once it listens.

    Raises RopePlanningError when `web_host` is not an address of this machine, RuntimeError (with
    the server's last stderr line) if the server exits before printing its URLs.
    """
    check_bindable(web_host)
    cmd = [sys.executable, "-u", "-m", "rope_planning.viz.meshcat_server", "--host", web_host,
           "--parent-pid", str(os.getpid())]
    # stderr goes to a file, not a pipe nobody reads (meshcat logs every websocket open and close).
    errors = tempfile.TemporaryFile()
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=errors, start_new_session=True)
    urls: dict[str, str] = {}
    assert proc.stdout is not None
    while len(urls) < 2:
        line = proc.stdout.readline().decode("utf-8", "replace").strip()
        if not line and proc.poll() is not None:
            errors.seek(0)
            tail = errors.read().decode("utf-8", "replace").strip().splitlines()[-1:]
            raise RuntimeError(f"the meshcat server exited with code {proc.returncode}"
                               + (f": {tail[0]}" if tail else ""))
        key, _, value = line.partition("=")
        if key in ("zmq_url", "web_url"):
            urls[key] = value
    return proc, urls["zmq_url"], urls["web_url"]


def check_bindable(host: str) -> None:
    """Refuse (RopePlanningError) a host this machine cannot listen on, before starting anything."""
    from rope_planning.errors import RopePlanningError

    try:
        family = socket.getaddrinfo(host, 0, type=socket.SOCK_STREAM)[0][0]
        with socket.socket(family, socket.SOCK_STREAM) as s:
            s.bind((host, 0))
    except (OSError, UnicodeError) as e:
        raise RopePlanningError(f"cannot listen on host {host!r}: {getattr(e, 'strerror', None) or e}") from None


def is_loopback_host(host: str) -> bool:
    """Whether every address `host` names is a loopback one (127.0.0.0/8, ::1, localhost): reachable from
    this machine only. An unspecified address (0.0.0.0, ::) means every interface: not loopback."""
    try:
        infos = socket.getaddrinfo(host, 0, type=socket.SOCK_STREAM)
    except (OSError, UnicodeError):
        return False
    for info in infos:
        ip = ipaddress.ip_address(str(info[4][0]).split("%", 1)[0])
        if not (getattr(ip, "ipv4_mapped", None) or ip).is_loopback:
            return False
    return bool(infos)


def exposure_warning(prog: str, host: str, port: int) -> str | None:
    """The warning line for a viewer listening on `host`:`port`, or None where `host` is loopback only."""
    if is_loopback_host(host):
        return None
    shown = f"[{host}]" if ":" in host else host
    return (f"{prog}: warning: the viewer listens on {shown}:{port}, reachable from other machines; anyone who "
            "reaches it can see the scene")


def _exit_with_parent(parent_pid: int) -> None:
    if os.getppid() != parent_pid:
        os._exit(0)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description="meshcat server: zmq on 127.0.0.1, the web viewer on --host")
    parser.add_argument("--host", default=LOOPBACK, help="address the web viewer listens on (default 127.0.0.1)")
    parser.add_argument("--parent-pid", type=int, help="exit when this process is no longer the parent")
    args = parser.parse_args(argv)
    bridge = HostBridge(web_host=args.host)
    if args.parent_pid:
        tornado.ioloop.PeriodicCallback(lambda: _exit_with_parent(args.parent_pid), 500).start()
    print(f"zmq_url={bridge.zmq_url}", flush=True)
    print(f"web_url={bridge.web_url}", flush=True)
    try:
        bridge.run()
    except KeyboardInterrupt:
        pass


if __name__ == "__main__":
    main()

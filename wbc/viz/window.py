"""Where meshcat commands go: a server over ZeroMQ, or a self-contained page.

A meshcat ``Visualizer`` sends every command (``set_object``,
``set_transform``, ``set_property``, ``set_animation``, ``delete``) to its
*window*.  Two windows here:

- :class:`ZmqWindow` talks to a meshcat server (``meshcat-server`` or one
  started by :class:`wbc.viz.server.MeshcatServer`) like meshcat's own, but
  with timeouts: a server that stops answering raises
  :class:`ViewerDisconnected` instead of hanging its caller;
- :class:`PageWindow` keeps the commands in memory (the scene tree a server
  would keep: the last object, transform and animation of each path, the
  properties in order) and writes them as one HTML file with meshcat's
  viewer script inlined: it opens in any browser, offline, without a server.

Commands are packed with msgpack in single precision (positions to ~0.1 µm at
robot scale, half the size).
"""

from __future__ import annotations

import base64
import html
import json
from pathlib import Path

import umsgpack


class ViewerDisconnected(RuntimeError):
    """The meshcat server did not answer in time."""


def pack(command) -> tuple[dict, bytes]:
    """A meshcat command (an object with ``lower()``, or its lowered dict) and its
    msgpack bytes."""
    data = command if isinstance(command, dict) else command.lower()
    return data, umsgpack.packb(data, force_float_precision="single")


class ZmqWindow:
    """A meshcat window on a server's ZeroMQ socket, with a ``timeout`` (s).

    Use it from one thread only (ZeroMQ sockets are not thread-safe)."""

    def __init__(self, zmq_url: str, timeout: float = 3.0) -> None:
        import zmq

        self.zmq_url = zmq_url
        self.timeout = float(timeout)
        self._zmq = zmq
        self._socket = None
        self._connect()

    def _connect(self) -> None:
        zmq = self._zmq
        if self._socket is not None:
            self._socket.close(linger=0)
        s = zmq.Context.instance().socket(zmq.REQ)
        ms = int(self.timeout * 1000)
        s.setsockopt(zmq.RCVTIMEO, ms)
        s.setsockopt(zmq.SNDTIMEO, ms)
        s.setsockopt(zmq.LINGER, 0)
        s.setsockopt(zmq.REQ_RELAXED, 1)
        s.setsockopt(zmq.REQ_CORRELATE, 1)
        s.connect(self.zmq_url)
        self._socket = s

    def _round_trip(self, frames: list[bytes]) -> bytes:
        try:
            self._socket.send_multipart(frames)
            return self._socket.recv()
        except self._zmq.Again:
            self._connect()
            raise ViewerDisconnected(f"the meshcat server at {self.zmq_url} did not answer "
                                     f"within {self.timeout:g} s") from None

    def request(self, verb: str) -> str:
        """A server request without a payload (``url``, ``get_scene``)."""
        return self._round_trip([verb.encode()]).decode("utf-8")

    def send(self, command) -> None:
        data, packed = pack(command)
        self._round_trip([data["type"].encode(), data.get("path", "").encode(), packed])

    def close(self) -> None:
        if self._socket is not None:
            self._socket.close(linger=0)
            self._socket = None


class _Node:
    __slots__ = ("object", "transform", "properties")

    def __init__(self) -> None:
        self.object: bytes | None = None
        self.transform: bytes | None = None
        self.properties: dict[str, bytes] = {}


class PageWindow:
    """A meshcat window that writes a self-contained HTML page (module docstring)."""

    def __init__(self) -> None:
        self.nodes: dict[str, _Node] = {}
        self.animation: bytes | None = None

    def _node(self, path: str) -> _Node:
        node = self.nodes.get(path)
        if node is None:
            node = self.nodes[path] = _Node()
        return node

    def send(self, command) -> None:
        data, packed = pack(command)
        kind, path = data["type"], data.get("path", "")
        if kind == "set_object":
            self._node(path).object = packed
        elif kind == "set_transform":
            self._node(path).transform = packed
        elif kind == "set_property":
            self._node(path).properties[data["property"]] = packed
        elif kind == "set_animation":
            self.animation = packed
        elif kind == "delete":
            for p in [p for p in self.nodes if p == path or p.startswith(path + "/")]:
                del self.nodes[p]

    def commands(self) -> list[bytes]:
        """Every command in replay order: objects, then properties and transforms,
        then the animation (so its tracks bind to the objects)."""
        out = [n.object for n in self.nodes.values() if n.object is not None]
        for n in self.nodes.values():
            out.extend(n.properties.values())
            if n.transform is not None:
                out.append(n.transform)
        if self.animation is not None:
            out.append(self.animation)
        return out

    def html(self, title: str = "wbc", head: str = "", body: str = "",
             data: dict | None = None) -> str:
        """The page: meshcat's viewer, the scene, then ``body`` (extra HTML and
        scripts; ``data`` is available to them as the JSON object ``WBC``)."""
        import meshcat

        js = (Path(meshcat.viewer_assets_path()) / "dist" / "main.min.js").read_text(
            encoding="utf-8")
        cmds = ",\n".join(f'"{base64.b64encode(c).decode()}"' for c in self.commands())
        payload = json.dumps(data or {}, separators=(",", ":")).replace("</", "<\\/")
        js = js.replace("</script", "<\\/script")
        return f"""<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="generator" content="wbc (meshcat {_meshcat_version()})">
<title>{html.escape(title)}</title>
<style>
  body {{ margin: 0; overflow: hidden; font: 13px/1.35 system-ui, sans-serif; }}
  #meshcat-pane {{ width: 100vw; height: 100vh; overflow: hidden; }}
</style>
{head}
</head>
<body>
<div id="meshcat-pane"></div>
<script>{js}</script>
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
var WBC = {payload};
(function () {{
  var cmds = [
{cmds}
  ];
  for (var i = 0; i < cmds.length; i++) {{
    var s = atob(cmds[i]), b = new Uint8Array(s.length);
    for (var j = 0; j < s.length; j++) b[j] = s.charCodeAt(j);
    viewer.handle_command_bytearray(b);
  }}
  cmds = null;
}})();
</script>
{body}
</body>
</html>
"""


def _meshcat_version() -> str:
    try:
        from importlib.metadata import version

        return version("meshcat")
    except Exception:  # pragma: no cover - metadata missing
        return "?"

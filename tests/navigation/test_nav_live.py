"""A run served live to Foxglove: ``LiveView`` starts a WebSocket server on a free localhost
port, a Foxglove WebSocket client's handshake is accepted and told of the run's channels while
``navigate`` drives, and the server stops cleanly."""

import base64
import json
import os
import socket

import pytest

from mtgnav.navigation import NavConfig, navigate
from mtgnav.navigation.benchmark import make_planner
from mtgnav.navigation.foxglove import TOPICS, LiveView

SUBPROTOCOL = "foxglove.sdk.v1"


class Client:
    """A minimal WebSocket client (RFC 6455) asking for the Foxglove subprotocol."""

    def __init__(self, port: int) -> None:
        self.sock = socket.create_connection(("127.0.0.1", port), timeout=10)
        key = base64.b64encode(os.urandom(16)).decode()
        request = (
            f"GET / HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nUpgrade: websocket\r\n"
            f"Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n"
            f"Sec-WebSocket-Protocol: {SUBPROTOCOL}\r\n\r\n"
        )
        self.sock.sendall(request.encode())
        reply = b""
        while b"\r\n\r\n" not in reply:
            chunk = self.sock.recv(4096)
            assert chunk, "the server closed the connection during the handshake"
            reply += chunk
        head, _, self.pending = reply.partition(b"\r\n\r\n")
        self.status, *headers = head.decode().split("\r\n")
        self.headers = [h.lower() for h in headers]

    def read(self, n: int) -> bytes:
        data, self.pending = self.pending[:n], self.pending[n:]
        while len(data) < n:
            chunk = self.sock.recv(n - len(data))
            assert chunk, "the server closed the connection"
            data += chunk
        return data

    def text_frames(self, n: int) -> list[dict]:
        """The JSON of the next ``n`` text frames (the server's frames are unmasked); binary
        frames (messages) are skipped."""
        out = []
        while len(out) < n:
            b0, b1 = self.read(2)
            size = b1 & 0x7F
            if size == 126:
                size = int.from_bytes(self.read(2), "big")
            elif size == 127:
                size = int.from_bytes(self.read(8), "big")
            payload = self.read(size)
            if b0 & 0x0F == 1:
                out.append(json.loads(payload))
        return out


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_live_view_serves_the_run_to_a_foxglove_client(lane):
    port = free_port()
    with LiveView(lane, (20.0, 6.0), port=port) as view:
        assert view.port == port
        client = Client(port)
        assert client.status.startswith("HTTP/1.1 101")
        assert f"sec-websocket-protocol: {SUBPROTOCOL}" in client.headers
        info, advertise = client.text_frames(2)
        assert info["op"] == "serverInfo" and info["name"] == "mtgnav"
        assert advertise["op"] == "advertise"
        assert {c["topic"]: c["schemaName"] for c in advertise["channels"]} == TOPICS
        run = navigate(lane, make_planner("geometric", lane), (5.0, 6.0, 0.0), (20.0, 6.0),
                       NavConfig(min_timeout=10.0), 0, listener=view)  # fmt: skip
        client.sock.close()
    assert run.plans and not run.scans  # the listener saw the scans; none were kept
    assert view.out.counts["/plan"] == len(run.plans)
    assert view.out.counts["/pose"] == -(-len(run.poses) // view.cfg.pose_stride)
    assert view.out.counts["/lidar"] == view.out.counts["/people"] > 0
    with pytest.raises(OSError):  # stopped: the port no longer accepts connections
        socket.create_connection(("127.0.0.1", port), timeout=2).close()

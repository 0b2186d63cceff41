"""A run served live to Foxglove (``mtgnav navigate --live [PORT]``): ``LiveView`` starts a
WebSocket server on a free localhost port, a Foxglove WebSocket client (a minimal one written
here: the SDK has none) is accepted, told of the run's channels and sent each plan as
``navigate`` makes it; the server stops cleanly, and a taken port is refused by name."""

import base64
import json
import os
import socket
import time

import pytest
from nav_worlds import settings

from mtgnav.cli import build_parser
from mtgnav.navigation import NavConfig, navigate
from mtgnav.navigation.benchmark import make_planner
from mtgnav.navigation.commands import navigate_command
from mtgnav.navigation.foxglove import TOPICS, LiveView
from mtgnav.planning.foxglove import LiveServerError
from mtgnav.world.io import save_semantic_map

SUBPROTOCOL = "foxglove.sdk.v1"


def port_closes(port: int, within: float = 10.0) -> bool:
    """Whether localhost ``port`` refuses connections within ``within`` seconds (the SDK's server
    stops its listener on a thread of its own, so a loaded machine may see it a moment late)."""
    deadline = time.monotonic() + within
    while time.monotonic() < deadline:
        try:
            socket.create_connection(("127.0.0.1", port), timeout=2).close()
        except OSError:
            return True
        time.sleep(0.1)
    return False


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

    def frame(self) -> tuple[int, bytes]:
        """The next frame's opcode (1 text, 2 binary) and payload (the server's are unmasked)."""
        b0, b1 = self.read(2)
        size = b1 & 0x7F
        if size == 126:
            size = int.from_bytes(self.read(2), "big")
        elif size == 127:
            size = int.from_bytes(self.read(8), "big")
        return b0 & 0x0F, self.read(size)

    def text_frames(self, n: int) -> list[dict]:
        """The JSON of the next ``n`` text frames; binary frames are skipped."""
        out = []
        while len(out) < n:
            opcode, payload = self.frame()
            if opcode == 1:
                out.append(json.loads(payload))
        return out

    def send(self, obj: dict) -> None:
        """A JSON text frame (masked, as a client's must be)."""
        data, mask = json.dumps(obj).encode(), os.urandom(4)
        head = (
            bytes([0x81, 0x80 | 126]) + len(data).to_bytes(2, "big")
            if len(data) > 125
            else (bytes([0x81, 0x80 | len(data)]))
        )
        self.sock.sendall(head + mask + bytes(b ^ mask[i % 4] for i, b in enumerate(data)))

    def messages(self, n: int) -> list[tuple[int, int, bytes]]:
        """The next ``n`` message-data frames: (subscription id, log time [ns], message)."""
        out = []
        while len(out) < n:
            opcode, payload = self.frame()
            if opcode == 2 and payload[0] == 1:  # binary opcode 1: message data
                sub = int.from_bytes(payload[1:5], "little")
                out.append((sub, int.from_bytes(payload[5:13], "little"), payload[13:]))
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
        plan_id = next(c["id"] for c in advertise["channels"] if c["topic"] == "/plan")
        client.send({"op": "subscribe", "subscriptions": [{"id": 7, "channelId": plan_id}]})
        time.sleep(0.5)  # the server takes the subscription before the run starts
        run = navigate(lane, make_planner("geometric", lane), (5.0, 6.0, 0.0), (20.0, 6.0),
                       NavConfig(min_timeout=10.0), 0, listener=view)  # fmt: skip
        # every plan reached the client as it happened, as a foxglove.Log at its sim time
        got = client.messages(len(run.plans))
        assert [sub for sub, _, _ in got] == [7] * len(run.plans)
        assert [ns for _, ns, _ in got] == [view.build.ns(p.t) for p in run.plans]
        assert run.plans[0].status.encode() in got[0][2]
        client.sock.close()
    assert run.plans and not run.scans  # the listener saw the scans; none were kept
    assert view.out.counts["/plan"] == len(run.plans)
    assert view.out.counts["/pose"] == -(-len(run.poses) // view.cfg.pose_stride)
    assert view.out.counts["/lidar"] == view.out.counts["/people"] > 0
    assert port_closes(port)  # stopped: the port no longer accepts connections


def test_navigate_live_serves_while_it_drives_and_frees_the_port(lane, tmp_path, capsys):
    save_semantic_map(lane.map, tmp_path / "lane.yaml")
    port = free_port()
    result = navigate_command(str(tmp_path / "lane.yaml"), "straight", tmp_path / "run",
                              (5.0, 6.0, 0.0), (20.0, 6.0), seed=3, settings=settings(),
                              progress=False, live=port)  # fmt: skip
    assert result["run"]["outcome"] == "reached"
    assert f"serving the run live on ws://127.0.0.1:{port}" in capsys.readouterr().err
    assert (tmp_path / "run" / "run.mcap").stat().st_size > 0  # the recording as without --live
    assert port_closes(port)


def test_a_taken_port_is_refused_by_name(lane, tmp_path):
    save_semantic_map(lane.map, tmp_path / "lane.yaml")
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        with pytest.raises(LiveServerError, match=rf"--live {port}: cannot serve on 127.0.0.1"):
            navigate_command(str(tmp_path / "lane.yaml"), "straight", None, (5.0, 6.0, 0.0),
                             (20.0, 6.0), settings=settings(), progress=False,
                             live=port)  # fmt: skip
    with pytest.raises(LiveServerError, match="--live 70000: a port is 0"):
        LiveView(lane, (20.0, 6.0), port=70000)


def test_live_option_defaults_to_foxglove_port():
    parser = build_parser()
    assert parser.parse_args(["navigate", "--live"]).live == 8765
    assert parser.parse_args(["navigate", "--live", "0"]).live == 0
    assert parser.parse_args(["navigate"]).live is None

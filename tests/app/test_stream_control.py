"""The stream's control socket against whoever reaches it: where it binds, the secret it asks
for off loopback, and messages meant to steer the robot wrong or to kill the stream."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
import zmq

from annotations.boxes import Box
from app.stream import StreamControl, TipSubscriber
from app.stream.publisher import StreamPublisher
from app.stream.sources import open_source
from tests.app.test_stream import _start_stream, _write_moving_tip
from tests.ports import free_port_pair
from tracker import build_tracker

REPO = Path(__file__).resolve().parents[2]
SECRET = "correct horse battery staple"

HOSTILE = [
    ("far outside the frame", {"cmd": "set_box", "box": [100000, 100000, 100010, 100010]}),
    ("a number of 1e300", {"cmd": "set_box", "box": [1e300, 1e300, 1e300 + 1e290, 1e300 + 1e290]}),
    ("the whole frame", {"cmd": "set_box", "box": [0, 0, 160, 160]}),
    ("a dot", {"cmd": "set_box", "box": [20, 20, 20.5, 20.5]}),
    ("booleans", {"cmd": "set_box", "box": [True, True, 12, 12]}),
    ("strings", {"cmd": "set_box", "box": ["1", "2", "13", "14"]}),
    ("five numbers", {"cmd": "set_box", "box": [1, 2, 13, 14, 5]}),
    ("no box", {"cmd": "set_box"}),
    ("a command that is a list", {"cmd": ["stop"]}),
]
RAW_HOSTILE = [
    ("infinity", b'{"cmd": "set_box", "box": [1e400, 0, 1e400, 12]}'),
    ("a 400-digit integer", b'{"cmd": "set_box", "box": [' + b"9" * 400 + b', 0, 12, 12]}'),
    ("a 5000-digit integer", b'{"cmd": "set_box", "box": [' + b"9" * 5000 + b', 0, 12, 12]}'),
    ("deep nesting", b"[" * 30000 + b"]" * 30000),  # within the size limit: parsed, and refused
    ("garbage", bytes(range(256)) * 4),
    ("not an object", b"[1, 2, 3]"),
    ("empty", b""),
]


class RunningStream:
    """A StreamPublisher on a replayed 160 px run in a thread, and a subscriber on it."""

    def __init__(self, folder: Path, truth, secret: str | None = None):
        self.port = free_port_pair()
        self.control_address = f"tcp://127.0.0.1:{self.port + 1}"
        self.publisher = StreamPublisher(open_source(str(folder), fps=30), build_tracker("ncc"), truth[0],
                                         f"tcp://127.0.0.1:{self.port}", control=self.control_address,
                                         control_secret=secret)
        self.subscriber = TipSubscriber(f"tcp://127.0.0.1:{self.port}")
        self.thread = threading.Thread(target=self.publisher.run, daemon=True)
        self.thread.start()

    def raw_request(self, data: bytes, timeout_ms: int = 5000) -> dict:
        socket = zmq.Context.instance().socket(zmq.REQ)
        socket.setsockopt(zmq.LINGER, 0)
        socket.connect(self.control_address)
        try:
            socket.send(data)
            assert socket.poll(timeout_ms, zmq.POLLIN), "the control socket did not answer"
            return json.loads(socket.recv())
        finally:
            socket.close()

    def still_publishing(self) -> dict:
        message = self.subscriber.receive(timeout_ms=10000)
        assert message is not None and self.thread.is_alive(), "the stream stopped"
        return message

    def close(self) -> None:
        self.publisher.stop()
        self.thread.join(timeout=10)
        self.subscriber.close()


@pytest.fixture
def moving_tip(tmp_path):
    return tmp_path / "run", _write_moving_tip(tmp_path / "run", frames=600, step=0.05)


def test_hostile_requests_are_answered_and_change_nothing(moving_tip):
    folder, truth = moving_tip
    stream = RunningStream(folder, truth)
    try:
        stream.still_publishing()
        with StreamControl(stream.control_address) as control:
            for what, request in HOSTILE:
                reply = control.request(request)
                assert reply["ok"] is False and reply["error"], what
                stream.still_publishing()
        for what, data in RAW_HOSTILE:
            reply = stream.raw_request(data)
            assert reply["ok"] is False, what
            stream.still_publishing()
        # A message over the size limit is dropped by ZeroMQ itself; the stream goes on.
        big = zmq.Context.instance().socket(zmq.REQ)
        big.setsockopt(zmq.LINGER, 0)
        big.connect(stream.control_address)
        big.send(b"x" * (2 * 1024 * 1024))
        assert not big.poll(1000, zmq.POLLIN)
        big.close()
        for _ in range(20):
            message = stream.still_publishing()
            assert max(message.box.x2, message.box.y2) <= 160 and message.box.width < 80
        with StreamControl(stream.control_address) as control:
            status = control.status()
            assert status["ok"] and status["refused_requests"] >= len(HOSTILE) + len(RAW_HOSTILE)
            good = Box(20.0, 20.0, 32.0, 32.0)
            assert control.set_box(good) == {"ok": True, "box": good.as_list()}
            for _ in range(30):
                if stream.still_publishing().box == good:
                    break
            else:
                pytest.fail("a box inside the frame was not taken")
    finally:
        stream.close()


def test_a_control_secret_is_required_when_set(moving_tip):
    folder, truth = moving_tip
    stream = RunningStream(folder, truth, secret=SECRET)
    try:
        stream.still_publishing()
        with StreamControl(stream.control_address) as anyone:
            for request in ({"cmd": "stop"}, {"cmd": "stop", "secret": "guess"}, {"cmd": "stop", "secret": 12345},
                            {"cmd": "set_box", "box": [20, 20, 32, 32], "secret": SECRET[:-1]}):
                reply = anyone.request(request)
                assert reply["ok"] is False and "secret" in reply["error"]
                stream.still_publishing()
        with StreamControl(stream.control_address, secret=SECRET) as operator:
            assert operator.status()["ok"] is True
            assert operator.stop() == {"ok": True, "stopping": True}
        stream.thread.join(timeout=10)
        assert not stream.thread.is_alive()
    finally:
        stream.close()


def listening_addresses(port: int) -> set[str]:
    """Local IPv4 addresses listening on ``port``, read from /proc/net/tcp."""
    found = set()
    for line in Path("/proc/net/tcp").read_text().splitlines()[1:]:
        fields = line.split()
        address, hex_port = fields[1].split(":")
        if int(hex_port, 16) == port and fields[3] == "0A":  # LISTEN
            found.add(".".join(str(int(address[i:i + 2], 16)) for i in (6, 4, 2, 0)))
    return found


@pytest.mark.skipif(not Path("/proc/net/tcp").exists(), reason="needs Linux's /proc/net/tcp")
def test_the_control_socket_binds_to_loopback_whatever_publish_binds(tmp_path):
    truth = _write_moving_tip(tmp_path / "run", frames=400, step=0.1)
    port = free_port_pair()
    command = [sys.executable, "-m", "app", "stream", str(tmp_path / "run"), "--init",
               ",".join(f"{v:.3f}" for v in truth[0].as_list()), "--publish", f"tcp://*:{port}", "--tracker", "ncc",
               "--fps", "20"]
    process = subprocess.Popen(command, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = process.stderr.readline()
        assert f"control on tcp://127.0.0.1:{port + 1}" in line, line
        deadline = time.monotonic() + 30
        while not listening_addresses(port + 1) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert listening_addresses(port) == {"0.0.0.0"}
        assert listening_addresses(port + 1) == {"127.0.0.1"}
        with StreamControl(f"tcp://127.0.0.1:{port + 1}") as control:
            assert control.stop()["ok"] is True
        assert process.wait(timeout=30) == 0
    finally:
        process.kill()


def test_off_loopback_the_control_socket_generates_a_secret_or_reads_one(tmp_path):
    truth = _write_moving_tip(tmp_path / "run", frames=400, step=0.1)
    port = free_port_pair()
    process = _start_stream(tmp_path / "run", truth[0], port, "--control", f"tcp://0.0.0.0:{port + 1}", "--fps", "20",
                            wait_s=0)
    try:
        lines = [process.stderr.readline() for _ in range(2)]
        secret = lines[1].split("control secret (generated; every control request must carry it): ")[1].strip()
        assert len(secret) >= 16
        with StreamControl(f"tcp://127.0.0.1:{port + 1}") as anyone:
            assert anyone.stop()["ok"] is False
        with StreamControl(f"tcp://127.0.0.1:{port + 1}", secret=secret) as operator:
            assert operator.stop()["ok"] is True
        assert process.wait(timeout=30) == 0
    finally:
        process.kill()

    secret_file = tmp_path / "secret.txt"
    secret_file.write_text(SECRET + "\n")
    process = _start_stream(tmp_path / "run", truth[0], port, "--control", f"tcp://0.0.0.0:{port + 1}", "--fps", "20",
                            "--control-secret-file", str(secret_file), wait_s=0)
    try:
        assert "control secret" not in process.stderr.readline()
        with StreamControl(f"tcp://127.0.0.1:{port + 1}", secret=SECRET) as operator:
            assert operator.stop()["ok"] is True
        assert process.wait(timeout=30) == 0
    finally:
        process.kill()


@pytest.mark.parametrize("options, expected", [
    (["--publish", "tcp://127.0.0.1:74476"], "port '74476' of tcp://127.0.0.1:74476 is not a port"),
    (["--publish", "tcp://127.0.0.1:0"], "is not a port"),
    (["--publish", "tcp://127.0.0.1:http"], "is not a port"),
    (["--publish", "udp://127.0.0.1:5555"], "not a ZeroMQ address"),
    (["--publish", "tcp://127.0.0.1:65535"], "give --control ADDRESS"),
    (["--publish", "tcp://127.0.0.1:5555", "--control", "tcp://127.0.0.1:99999"], "--control"),
])
def test_bad_addresses_are_one_line_exit_2(tmp_path, options, expected):
    truth = _write_moving_tip(tmp_path / "run", frames=2)
    result = subprocess.run(
        [sys.executable, "-m", "app", "stream", str(tmp_path / "run"), "--init",
         ",".join(f"{v:.3f}" for v in truth[0].as_list()), "--tracker", "ncc", *options],
        cwd=REPO, capture_output=True, text=True, timeout=60, env=dict(os.environ),
    )
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("tiptrack: error: ") and expected in lines[0], result.stderr


def test_a_short_control_secret_is_refused(tmp_path):
    truth = _write_moving_tip(tmp_path / "run", frames=2)
    result = subprocess.run(
        [sys.executable, "-m", "app", "stream", str(tmp_path / "run"), "--init",
         ",".join(f"{v:.3f}" for v in truth[0].as_list()), "--tracker", "ncc", "--publish", "tcp://127.0.0.1:5555",
         "--control", "tcp://0.0.0.0:5556"],
        cwd=REPO, capture_output=True, text=True, timeout=60, env=dict(os.environ, TIPTRACK_CONTROL_SECRET="short"),
    )
    assert result.returncode == 2 and "at least 16 characters" in result.stderr

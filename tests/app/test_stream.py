"""tiptrack stream / listen over loopback: schema, order, accuracy, control, shutdown."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from annotations.boxes import Box
from app.stream import StreamControl, TipSubscriber
from app.stream.messages import TipMessage
from tests.ports import free_port_pair

REPO = Path(__file__).resolve().parents[2]
BOX_SIZE = 12.0


def _write_moving_tip(folder: Path, frames: int, step: float = 1.5) -> list[Box]:
    """A dark 12 px tip on a noisy mid-grey field, moving slowly to the lower right."""
    folder.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(3)
    boxes = []
    for k in range(frames):
        image = np.full((160, 160), 150, np.float32)
        cx, cy = 50.0 + step * k, 60.0 + 0.6 * step * k
        yy, xx = np.mgrid[0:160, 0:160] + 0.5
        image -= 90.0 * np.exp(-(((xx - cx) ** 2 + (yy - cy) ** 2) / (2 * 3.0**2)))
        image += rng.normal(0, 4, image.shape)
        cv2.imwrite(str(folder / f"frame_{k:04d}.png"), np.clip(image, 0, 255).astype(np.uint8))
        boxes.append(Box.from_center(cx, cy, BOX_SIZE))
    return boxes


def _start_stream(sequence: Path, box: Box, port: int, *extra: str, tracker: str = "ncc",
                  wait_s: int = 30) -> subprocess.Popen:
    command = [
        sys.executable, "-m", "app", "stream", str(sequence),
        "--init", ",".join(f"{v:.3f}" for v in box.as_list()),
        "--publish", f"tcp://127.0.0.1:{port}",
        "--tracker", tracker, "--wait-subscriber", str(wait_s), *extra,
    ]
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    return subprocess.Popen(command, cwd=REPO, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _receive(subscriber: TipSubscriber, count: int, timeout_ms: int) -> list[tuple[dict, float]]:
    """``count`` messages, schema-checked, each with its time of receipt."""
    received = []
    while len(received) < count:
        got = subscriber.receive_raw(timeout_ms=timeout_ms)
        assert got is not None, "the stream stopped publishing"
        received.append((_check_schema(got[0]), got[1]))
    return received


def _check_schema(raw: bytes) -> dict:
    message = json.loads(raw)
    assert set(message) == {"frame", "t_capture", "t_publish", "box", "center", "confidence", "lost"}
    assert isinstance(message["frame"], int)
    x1, y1, x2, y2 = message["box"]
    assert x1 < x2 and y1 < y2
    assert message["center"] == pytest.approx([(x1 + x2) / 2, (y1 + y2) / 2], abs=0.01)
    assert 0.0 <= message["confidence"] <= 1.0
    assert isinstance(message["lost"], bool)
    assert message["t_capture"] <= message["t_publish"]
    return message


def test_stream_publishes_every_frame_in_order_and_on_target(tmp_path):
    truth = _write_moving_tip(tmp_path / "run", frames=40)
    port = free_port_pair()
    process = _start_stream(tmp_path / "run", truth[0], port)
    try:
        with TipSubscriber(f"tcp://127.0.0.1:{port}") as subscriber:
            timed = _receive(subscriber, 40, timeout_ms=30000)
        out, err = process.communicate(timeout=60)
    finally:
        process.kill()
    assert all(t_receive >= message["t_publish"] - 0.01 for message, t_receive in timed)
    received = [message for message, _ in timed]
    assert process.returncode == 0, err
    assert [m["frame"] for m in received] == list(range(40))
    errors = [Box.from_list(m["box"]).center_distance(truth[m["frame"]]) for m in received]
    assert max(errors) < 3.0
    assert not any(m["lost"] for m in received)
    summary = json.loads(out.strip().splitlines()[-1])
    assert summary["frames_published"] == 40 and summary["frames_dropped"] == 0
    assert TipMessage.from_json(json.dumps(received[5])).frame == 5


def test_control_pause_resume_set_box_and_stop(tmp_path):
    truth = _write_moving_tip(tmp_path / "run", frames=400, step=0.2)
    port = free_port_pair()
    process = _start_stream(tmp_path / "run", truth[0], port, "--fps", "40")
    try:
        with TipSubscriber(f"tcp://127.0.0.1:{port}") as subscriber, StreamControl(f"tcp://127.0.0.1:{port + 1}") as control:
            assert subscriber.receive(timeout_ms=30000) is not None
            assert control.pause() == {"ok": True, "paused": True}
            while subscriber.receive(timeout_ms=500) is not None:
                pass  # drain what was in flight
            assert subscriber.receive(timeout_ms=700) is None, "messages kept coming while paused"
            assert control.status()["paused"] is True
            assert control.resume()["paused"] is False
            resumed = subscriber.receive(timeout_ms=5000)
            assert resumed is not None
            new_box = Box(20.0, 20.0, 32.0, 32.0)
            assert control.set_box(new_box)["ok"] is True
            for _ in range(20):
                message = subscriber.receive(timeout_ms=5000)
                assert message is not None
                if message.box == new_box:
                    assert message.confidence == 1.0
                    break
            else:
                pytest.fail("the new box was never published")
            assert control.request({"cmd": "jump"})["ok"] is False
            assert control.stop()["ok"] is True
        out, err = process.communicate(timeout=30)
    finally:
        process.kill()
    assert process.returncode == 0, err
    summary = json.loads(out.strip().splitlines()[-1])
    assert summary["frames_published"] > 0


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_stream_and_listen_shut_down_cleanly_on_signals(tmp_path, signum):
    truth = _write_moving_tip(tmp_path / "run", frames=400, step=0.2)
    port = free_port_pair()
    stream = _start_stream(tmp_path / "run", truth[0], port, "--fps", "30", "--control", "none")
    listen = subprocess.Popen(
        [sys.executable, "-m", "app", "listen", f"tcp://127.0.0.1:{port}"],
        cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        env=dict(os.environ, PYTHONUNBUFFERED="1"),
    )
    try:
        lines = [listen.stdout.readline() for _ in range(5)]
        for line in lines:
            _check_schema(line.encode())
        listen.send_signal(signum)
        assert listen.wait(timeout=20) == 0
        stream.send_signal(signum)
        out, err = stream.communicate(timeout=30)
        assert stream.returncode == 0, err
        assert "Traceback" not in err
        assert json.loads(out.strip().splitlines()[-1])["frames_published"] >= 5
    finally:
        listen.kill()
        stream.kill()


def test_bad_input_is_one_line_exit_2(tmp_path):
    result = subprocess.run(
        [sys.executable, "-m", "app", "stream", str(tmp_path / "missing"), "--init", "1,2,3,4",
         "--publish", "tcp://127.0.0.1:1", "--tracker", "ncc"],
        cwd=REPO, capture_output=True, text=True, timeout=60,
    )
    assert result.returncode == 2
    assert result.stderr.startswith("tiptrack: error: ") and len(result.stderr.strip().splitlines()) == 1
    result = subprocess.run(
        [sys.executable, "-m", "app", "stream", str(tmp_path), "--init", "5,5,1,1", "--publish", "tcp://127.0.0.1:1"],
        cwd=REPO, capture_output=True, text=True, timeout=60,
    )
    assert result.returncode == 2 and "--init" in result.stderr


def test_siamese_stream_follows_a_generated_coronary_run(tmp_path):
    from annotations.synthetic import generate_case, write_case

    case = generate_case(9411, frames=30, size=512)
    write_case(case, tmp_path / "case")
    port = free_port_pair()
    process = _start_stream(tmp_path / "case" / "run.dcm", case.boxes[0], port, "--control", "none",
                            tracker="siamese", wait_s=60)
    try:
        with TipSubscriber(f"tcp://127.0.0.1:{port}") as subscriber:
            received = [message for message, _ in _receive(subscriber, 30, timeout_ms=60000)]
        out, err = process.communicate(timeout=60)
    finally:
        process.kill()
    assert process.returncode == 0, err
    assert [m["frame"] for m in received] == list(range(30))
    # What is published is what the tracker gives on the same frames, to the message's rounding...
    from annotations.sequence import open_sequence
    from tracker import build_tracker

    sequence = open_sequence(tmp_path / "case" / "run.dcm")
    tracker = build_tracker("siamese")
    tracker.init(sequence.frame(0), Box(*(round(v, 3) for v in case.boxes[0].as_list())))  # as --init gave it
    for message in received[1:]:
        box, confidence = tracker.update(sequence.frame(message["frame"]))
        assert message["box"] == pytest.approx(box.as_list(), abs=2e-3)
        assert message["confidence"] == pytest.approx(confidence, abs=1e-4)
        assert message["lost"] == (confidence < 0.25 or tracker.lost)  # the bar, or the tracker's own lost state
    # ...and it is on the tip, within the 2 px the confidence is calibrated to (this 30-frame
    # run's tip is lost to a look-alike in its last frames, as the benchmark reports for some
    # runs: the first two thirds are checked against the truth).
    errors = [Box.from_list(m["box"]).center_distance(case.boxes[m["frame"]]) for m in received[:20]]
    assert max(errors) < 2.0, errors

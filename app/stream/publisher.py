"""Track a source and publish one message per frame on a ZeroMQ PUB socket.

All sockets live in the tracking thread (ZeroMQ sockets are not thread-safe); a live
source is read by a capture thread into a one-frame slot, so a slow tracker always works
on the newest frame and never builds a queue. Control requests (set a new box, pause,
resume, status, stop) are answered between frames on a REP socket, guarded as
``app.stream.control`` says: a secret where one is set, a checked box, an answer to any
message.
"""

from __future__ import annotations

import json
import threading
import time
from dataclasses import dataclass, field

import numpy as np
import zmq

from annotations.boxes import Box
from annotations.errors import BadInputError
from app.stream.control import MAX_REQUEST_BYTES, check_control_box, parse_request, secret_matches
from app.stream.messages import TipMessage
from app.stream.sources import CapturedFrame, LatestFrameSlot
from tracker.base import Tracker


@dataclass
class StreamStats:
    published: int = 0
    dropped: int = 0
    started: float = field(default_factory=time.time)
    decode_ms: list[float] = field(default_factory=list)
    track_ms: list[float] = field(default_factory=list)
    publish_ms: list[float] = field(default_factory=list)
    capture_to_publish_ms: list[float] = field(default_factory=list)

    def summary(self) -> dict:
        duration = max(time.time() - self.started, 1e-9)

        def percentiles(values: list[float]) -> dict:
            if not values:
                return {"p50": None, "p95": None, "mean": None}
            array = np.asarray(values)
            return {
                "p50": round(float(np.percentile(array, 50)), 3),
                "p95": round(float(np.percentile(array, 95)), 3),
                "mean": round(float(array.mean()), 3),
            }

        return {
            "frames_published": self.published,
            "frames_dropped": self.dropped,
            "duration_s": round(duration, 3),
            "fps": round(self.published / duration, 2),
            "decode_ms": percentiles(self.decode_ms),
            "track_ms": percentiles(self.track_ms),
            "publish_ms": percentiles(self.publish_ms),
            "capture_to_publish_ms": percentiles(self.capture_to_publish_ms),
        }


def _bind(socket: zmq.Socket, address: str, option: str) -> None:
    try:
        socket.bind(address)
    except zmq.ZMQError as exc:
        socket.close(linger=0)
        raise BadInputError(f"cannot bind {address}: {exc}", option) from None


class StreamPublisher:
    def __init__(
        self,
        source,
        tracker: Tracker,
        init_box: Box,
        publish: str,
        control: str | None = None,
        lost_below: float = 0.25,
        context: zmq.Context | None = None,
        control_secret: str | None = None,
    ):
        self.source = source
        self.tracker = tracker
        self.init_box = init_box
        self.lost_below = lost_below
        self.control_secret = control_secret
        self.refused_requests = 0
        sequence = getattr(source, "sequence", None)
        self._frame_size = None if sequence is None else (sequence.height, sequence.width)
        self.stats = StreamStats()
        self._stop = threading.Event()
        self._paused = False
        self._pending_box: Box | None = init_box
        self._pending_unchecked = False  # a set_box that came before any frame: checked on the first
        self._last_box = init_box
        context = context or zmq.Context.instance()
        # XPUB behaves as PUB for subscribers and also tells us when one has joined.
        self.pub = context.socket(zmq.XPUB)
        self.pub.setsockopt(zmq.SNDHWM, 1000)
        _bind(self.pub, publish, "--publish")
        self.control = None
        if control:
            self.control = context.socket(zmq.REP)
            self.control.setsockopt(zmq.MAXMSGSIZE, MAX_REQUEST_BYTES)
            try:
                _bind(self.control, control, "--control")
            except BadInputError:
                self.pub.close(linger=0)
                raise
        self.poller = zmq.Poller()
        self.poller.register(self.pub, zmq.POLLIN)
        if self.control is not None:
            self.poller.register(self.control, zmq.POLLIN)

    # --- lifecycle -------------------------------------------------------------
    def stop(self) -> None:
        """Safe from a signal handler or another thread."""
        self._stop.set()

    def wait_for_subscriber(self, timeout_s: float) -> bool:
        deadline = time.time() + timeout_s
        while time.time() < deadline and not self._stop.is_set():
            if self.pub.poll(50, zmq.POLLIN):
                message = self.pub.recv()
                if message[:1] == b"\x01":
                    return True
        return False

    def run(self) -> dict:
        try:
            if getattr(self.source, "live", False):
                self._run_live()
            else:
                self._run_pulled()
        finally:
            self.close()
        return self.stats.summary()

    def close(self) -> None:
        self.pub.close(linger=2000)
        if self.control is not None:
            self.control.close(linger=0)
        close = getattr(self.source, "close", None)
        if close:
            close()

    # --- loops -----------------------------------------------------------------
    def _run_pulled(self) -> None:
        for captured in self.source:
            self._serve_requests(0)
            while self._paused and not self._stop.is_set():
                self._serve_requests(50)
            if self._stop.is_set():
                return
            self._process(captured)

    def _run_live(self) -> None:
        slot = LatestFrameSlot()

        def capture() -> None:
            try:
                for captured in self.source:
                    if self._stop.is_set():
                        break
                    slot.put(captured)
            finally:
                slot.close()

        thread = threading.Thread(target=capture, name="tiptrack-capture", daemon=True)
        thread.start()
        while not self._stop.is_set():
            self._serve_requests(0)
            try:
                captured = slot.take(timeout=0.05)
            except EOFError:
                break
            self.stats.dropped = slot.dropped
            if captured is None or self._paused:
                continue  # frames that arrive while paused are skipped on purpose, not dropped
            self._process(captured)
        self._stop.set()
        thread.join(timeout=2.0)
        self.stats.dropped = slot.dropped

    def _process(self, captured: CapturedFrame) -> None:
        t0 = time.perf_counter()
        self._frame_size = tuple(captured.image.shape[:2])
        pending, self._pending_box = self._pending_box, None
        if pending is not None and self._pending_unchecked:
            self._pending_unchecked = False
            try:
                check_control_box(pending.as_list(), self._frame_size)
            except ValueError:
                self.refused_requests += 1
                pending = None
        if pending is not None:
            self.tracker.init(captured.image, pending)
            box, confidence = pending, 1.0
        else:
            box, confidence = self.tracker.update(captured.image)
        t1 = time.perf_counter()
        self._last_box = box
        confidence = float(min(max(confidence, 0.0), 1.0))
        # Lost where the confidence is under the bar or the tracker itself holds the target lost.
        lost = confidence < self.lost_below or bool(getattr(self.tracker, "lost", False))
        message = TipMessage(captured.index, captured.t_capture, 0.0, box, confidence, lost)
        t_publish = time.time()
        payload = TipMessage(
            message.frame, message.t_capture, t_publish, message.box, message.confidence, message.lost
        ).to_json()
        self.pub.send(payload)
        t2 = time.perf_counter()
        self.stats.published += 1
        self.stats.decode_ms.append(captured.decode_ms)
        self.stats.track_ms.append((t1 - t0) * 1000.0)
        self.stats.publish_ms.append((t2 - t1) * 1000.0)
        self.stats.capture_to_publish_ms.append((t_publish - captured.t_capture) * 1000.0)

    # --- control ---------------------------------------------------------------
    def _serve_requests(self, timeout_ms: int) -> None:
        events = dict(self.poller.poll(timeout_ms))
        if self.pub in events:
            while self.pub.poll(0, zmq.POLLIN):
                self.pub.recv()  # (un)subscription notices: nothing to do
        if self.control is not None and self.control in events:
            data = self.control.recv()
            try:
                reply = self._handle(parse_request(data))
            except Exception as exc:  # any message gets an answer; none stops the stream
                self.refused_requests += 1
                reply = {"ok": False, "error": str(exc)[:300] or type(exc).__name__}
            self.control.send(json.dumps(reply).encode("utf-8"))

    def _handle(self, request: dict) -> dict:
        if self.control_secret is not None and not secret_matches(request.get("secret"), self.control_secret):
            raise ValueError("this control socket needs its secret: {\"cmd\": ..., \"secret\": ...}")
        command = request["cmd"]
        if command == "set_box":
            box = check_control_box(request.get("box"), self._frame_size)
            self._pending_box, self._pending_unchecked = box, self._frame_size is None
            return {"ok": True, "box": box.as_list()}
        if command == "pause":
            self._paused = True
            return {"ok": True, "paused": True}
        if command == "resume":
            self._paused = False
            return {"ok": True, "paused": False}
        if command == "status":
            return {"ok": True, "paused": self._paused, "box": self._last_box.as_list(3),
                    "refused_requests": self.refused_requests, **self.stats.summary()}
        if command == "stop":
            self._stop.set()
            return {"ok": True, "stopping": True}
        return {"ok": False, "error": f"unknown command {command!r}; use set_box, pause, resume, status or stop"}

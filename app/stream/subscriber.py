"""What a robot controller calls: receive tip messages, and steer the stream."""

from __future__ import annotations

import time

import zmq

from annotations.boxes import Box
from app.stream.messages import TipMessage


class TipSubscriber:
    """Subscribe to a ``tiptrack stream``.

    ``latest_only=True`` keeps just the newest message (ZeroMQ CONFLATE): what a control
    loop wants, since a stale tip position is worse than a skipped one.
    """

    def __init__(self, address: str, latest_only: bool = False, context: zmq.Context | None = None):
        self.address = address
        self.socket = (context or zmq.Context.instance()).socket(zmq.SUB)
        if latest_only:
            self.socket.setsockopt(zmq.CONFLATE, 1)
        self.socket.setsockopt(zmq.SUBSCRIBE, b"")
        self.socket.connect(address)

    def receive(self, timeout_ms: int | None = 1000) -> TipMessage | None:
        """The next message, or None when none came within ``timeout_ms``."""
        if timeout_ms is not None and not self.socket.poll(timeout_ms, zmq.POLLIN):
            return None
        return TipMessage.from_json(self.socket.recv())

    def receive_raw(self, timeout_ms: int | None = 1000) -> tuple[bytes, float] | None:
        """The next message's bytes and the wall time it was received."""
        if timeout_ms is not None and not self.socket.poll(timeout_ms, zmq.POLLIN):
            return None
        data = self.socket.recv()
        return data, time.time()

    def close(self) -> None:
        self.socket.close(linger=0)

    def __enter__(self) -> "TipSubscriber":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class StreamControl:
    """REQ client for the stream's control socket (``secret``: the stream's control secret, when it has one)."""

    def __init__(self, address: str, timeout_ms: int = 3000, context: zmq.Context | None = None,
                 secret: str | None = None):
        self.address = address
        self.timeout_ms = timeout_ms
        self.secret = secret
        self._context = context or zmq.Context.instance()
        self._socket = self._new_socket()

    def _new_socket(self) -> zmq.Socket:
        socket = self._context.socket(zmq.REQ)
        socket.setsockopt(zmq.LINGER, 0)
        socket.connect(self.address)
        return socket

    def request(self, command: dict) -> dict:
        if self.secret is not None and "secret" not in command:
            command = {**command, "secret": self.secret}
        self._socket.send_json(command)
        if not self._socket.poll(self.timeout_ms, zmq.POLLIN):
            # A REQ socket that missed its reply is stuck: replace it.
            self._socket.close()
            self._socket = self._new_socket()
            raise TimeoutError(f"no reply from {self.address} within {self.timeout_ms} ms")
        return self._socket.recv_json()

    def set_box(self, box: Box) -> dict:
        return self.request({"cmd": "set_box", "box": box.as_list()})

    def pause(self) -> dict:
        return self.request({"cmd": "pause"})

    def resume(self) -> dict:
        return self.request({"cmd": "resume"})

    def status(self) -> dict:
        return self.request({"cmd": "status"})

    def stop(self) -> dict:
        return self.request({"cmd": "stop"})

    def close(self) -> None:
        self._socket.close()

    def __enter__(self) -> "StreamControl":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

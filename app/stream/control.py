"""The stream's control socket: where it binds, who may use it, and what a request may ask.

A robot acts on what the stream publishes, so the control socket is guarded like a door:

* it binds to loopback (``tcp://127.0.0.1:<publish port + 1>``) unless ``--control`` names
  another address, whatever interface ``--publish`` uses;
* bound anywhere else it requires a shared secret (at least ``MIN_SECRET_LENGTH``
  characters) in every request (``{"cmd": ..., "secret": ...}``);
* ``set_box`` takes four finite numbers that make a box inside the frame, of a size a tip
  can have (``check_control_box``);
* any message at all gets an answer and leaves the stream running: garbage, huge numbers,
  deep nesting, a message over ``MAX_REQUEST_BYTES`` (dropped by ZeroMQ itself).
"""

from __future__ import annotations

import hmac
import json
import math
import re
import secrets

from annotations.boxes import Box
from annotations.errors import BadInputError
from app.loopback import is_loopback

MIN_SECRET_LENGTH = 16
MAX_REQUEST_BYTES = 64 * 1024
MIN_BOX_SIDE_PX = 2.0
MAX_BOX_FRACTION = 0.5  # a tip's box is at most half the frame's shorter side
SECRET_VARIABLE = "TIPTRACK_CONTROL_SECRET"

_TCP = re.compile(r"tcp://(?P<host>\[[^\]]+\]|[^:/\[\]]+):(?P<port>[^:/]+)")


def parse_address(address: str, option: str) -> tuple[str, int] | None:
    """(host, port) of a ``tcp://HOST:PORT`` address, None for ipc:// and inproc://; BadInputError otherwise."""
    if not isinstance(address, str) or not address:
        raise BadInputError("an address is needed, e.g. tcp://127.0.0.1:5555", option)
    if address.startswith(("ipc://", "inproc://")):
        return None
    match = _TCP.fullmatch(address)
    if match is None:
        raise BadInputError(f"not a ZeroMQ address: {address!r} (expected tcp://HOST:PORT, ipc://PATH or inproc://NAME)",
                            option)
    port_text = match.group("port")
    if not port_text.isdigit() or not 1 <= int(port_text) <= 65535:
        raise BadInputError(f"port {port_text!r} of {address} is not a port (1..65535)", option)
    return match.group("host"), int(port_text)


def default_control_address(publish: str) -> str | None:
    """Loopback, on the port after the publish port (None for a publish address without a port)."""
    parsed = parse_address(publish, "--publish")
    if parsed is None:
        return None
    port = parsed[1] + 1
    if port > 65535:
        raise BadInputError(f"the control socket would take port {port}; give --control ADDRESS", "--publish")
    return f"tcp://127.0.0.1:{port}"


def control_needs_secret(address: str) -> bool:
    parsed = parse_address(address, "--control")
    if parsed is None:
        return address.startswith("ipc://")  # a socket file other users may reach; inproc stays in-process
    return not is_loopback(parsed[0])


def checked_secret(secret: str | None, where: str) -> str:
    secret = (secret or "").strip()
    if len(secret) < MIN_SECRET_LENGTH:
        raise BadInputError(f"the control secret must have at least {MIN_SECRET_LENGTH} characters", where)
    return secret


def generated_secret() -> str:
    return secrets.token_urlsafe(24)


def secret_matches(given, expected: str) -> bool:
    return isinstance(given, str) and hmac.compare_digest(given.encode("utf-8"), expected.encode("utf-8"))


def parse_request(data: bytes) -> dict:
    """One control request as a JSON object; ValueError saying why not."""
    try:
        request = json.loads(data.decode("utf-8"))
    except (ValueError, UnicodeDecodeError, RecursionError) as exc:
        raise ValueError(f"not a JSON request ({type(exc).__name__})") from None
    if not isinstance(request, dict):
        raise ValueError("a request is a JSON object such as {\"cmd\": \"status\"}")
    if not isinstance(request.get("cmd"), str):
        raise ValueError("a request needs \"cmd\": set_box, pause, resume, status or stop")
    return request


def check_control_box(values, frame_size: tuple[int, int] | None) -> Box:
    """A ``set_box`` box: four finite numbers, a box inside the frame, a tip's size; ValueError otherwise.

    ``frame_size`` is (height, width) of the frames tracked, None before the first frame of
    a live source (the box is checked again against that frame).
    """
    if not isinstance(values, list) or len(values) != 4:
        raise ValueError("box must be [x1, y1, x2, y2]")
    numbers = []
    for value in values:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError("box coordinates must be numbers")
        try:
            number = float(value)
        except OverflowError:
            raise ValueError("box coordinate too large") from None
        if not math.isfinite(number):
            raise ValueError("box coordinates must be finite")
        numbers.append(number)
    box = Box.from_list(numbers)  # x1 < x2, y1 < y2
    if frame_size is not None:
        height, width = frame_size
        if box.x1 < 0 or box.y1 < 0 or box.x2 > width or box.y2 > height:
            raise ValueError(f"box {box.as_list(1)} is not inside the {width}x{height} frame")
        largest = MAX_BOX_FRACTION * min(height, width)
        if max(box.width, box.height) > largest:
            raise ValueError(f"a box side of {max(box.width, box.height):.1f} px is no tip's (at most {largest:.0f} px here)")
    if min(box.width, box.height) < MIN_BOX_SIDE_PX:
        raise ValueError(f"a box side of {min(box.width, box.height):.2f} px is too small (at least {MIN_BOX_SIDE_PX:g} px)")
    return box

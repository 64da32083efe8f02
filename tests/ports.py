"""Ports for test servers that need two neighbouring ones (the stream's publish and control)."""

from __future__ import annotations

import socket


def free_port_pair() -> int:
    """A port P such that P and P + 1 are free on 127.0.0.1 (publish and control)."""
    for _ in range(50):
        with socket.socket() as probe:
            probe.bind(("127.0.0.1", 0))
            port = probe.getsockname()[1]
        try:
            with socket.socket() as second:
                second.bind(("127.0.0.1", port + 1))
            return port
        except OSError:
            continue
    raise RuntimeError("no free port pair")

"""Small networking helpers shared by the plugins that start local servers (the llama.cpp
server, a rosmaster) and by the tests that start them."""

from __future__ import annotations

import socket

__all__ = ["LOOPBACK", "free_port"]

#: where every server oslkit or its tests start listens
LOOPBACK = "127.0.0.1"


def free_port(host: str = LOOPBACK) -> int:
    """A TCP port on ``host`` that nothing listens on right now (another process may still take
    it before the caller binds it: callers that start a server retry on a clash)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind((host, 0))
        return int(sock.getsockname()[1])

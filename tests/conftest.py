"""Fixtures shared by the Zenoh tests: a free loopback port and peer sessions closed after the test.

Every session is opened by ``drivers.zenoh.open_session``: multicast scouting off, explicit
``tcp/127.0.0.1:PORT`` endpoints only (nothing leaves the machine).
"""
from __future__ import annotations

import pytest

from drivers.zenoh import open_session
from runtime_helpers import free_port


@pytest.fixture
def zenoh_port() -> int:
    """A TCP port on 127.0.0.1 that was free a moment ago (for a listener the test starts)."""
    return free_port()


@pytest.fixture
def zenoh_peer():
    """``zenoh_peer(connect=PORT)`` or ``zenoh_peer(listen=PORT)``: a peer session on loopback;
    every session opened this way is closed when the test ends, pass or fail."""
    sessions = []

    def open_peer(connect: int | None = None, listen: int | None = None):
        if (connect is None) == (listen is None):
            raise ValueError("zenoh_peer: give exactly one of connect= or listen=")
        endpoints = [f"tcp/127.0.0.1:{connect if connect is not None else listen}"]
        session = open_session(connect=endpoints) if connect is not None else open_session(listen=endpoints)
        sessions.append(session)
        return session

    yield open_peer
    for session in reversed(sessions):
        session.close()

"""A dynamixel_sdk port whose packet timeouts have slack, for tests against an emulated bus.

The SDK times a reply out after about 34 ms of wall clock (two 16 ms USB latency timers and 2 ms).
The emulators (the Python vbus, simavr) answer on time in their own clock, but on a loaded
2-core machine their process can be descheduled for longer than that; the slack keeps a
scheduler hiccup from reading as a lost packet. What the tests assert about the emulated device
(its reply and drop counters, its registers) stays strict.
"""

from __future__ import annotations

from typing import Any

#: Added to every packet timeout, ms.
SLACK_MS = 250.0


def add_timeout_slack(port: Any, slack_ms: float = SLACK_MS) -> Any:
    """Make ``port`` (an ``sdk.PortHandler``) wait ``slack_ms`` longer for every reply; returns it."""
    set_timeout = port.setPacketTimeout

    def with_slack(packet_length: int) -> None:
        set_timeout(packet_length)
        port.packet_timeout += slack_ms

    port.setPacketTimeout = with_slack
    return port


def slack_for_every_backend_port(monkeypatch: Any) -> None:
    """Every port the backends open (``DxlBus.open``) waits with slack for replies, and a Sync Read
    as long for the last servo's answer: on a loaded host the bus threads can be descheduled past
    the SDK's 34 ms, which is not a lost servo. For an autouse fixture of a test module."""
    from robodance.backends.dynamixel.bus import DxlBus

    opened = DxlBus.open

    def open_with_slack(self: DxlBus) -> DxlBus:
        out = opened(self)
        add_timeout_slack(self._port)
        return out

    monkeypatch.setattr(DxlBus, "open", open_with_slack)
    monkeypatch.setattr("robodance.backends.dynamixel.bus._SYNC_READ_TIMEOUT", 0.034 + SLACK_MS / 1000)

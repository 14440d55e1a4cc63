"""``robodance scan``: which servos answer on a port, at which baud, as which model; and a robot
config drafted from what was found (the maker's first step with a robot that is not robodancer).
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Final

from robodance.backends.dynamixel.tables import model_by_number

__all__ = ["FACTORY_BAUD", "XSERIES_BAUDS", "Found", "draft_config", "scan"]

log = logging.getLogger(__name__)

#: Every X-series Baud Rate (8) value the SDK can set (4.5 Mbps is X-series but not SDK 4.1.0).
XSERIES_BAUDS: Final[tuple[int, ...]] = (57600, 1_000_000, 115200, 2_000_000, 3_000_000, 4_000_000, 9600)
#: What a servo out of the box talks at (Baud Rate (8) = 1).
FACTORY_BAUD: Final[int] = 57600


@dataclass(frozen=True)
class Found:
    """A servo that answered a PING."""

    id: int
    baud: int
    model_number: int
    firmware: int
    protocol: float = 2.0

    @property
    def model(self) -> str:
        spec = model_by_number(self.model_number)
        return spec.name if spec else f"unknown model {self.model_number}"


def scan(
    port: str,
    bauds: Sequence[int],
    ids: Iterable[int] | None = None,
    *,
    on_baud: Callable[[int], None] | None = None,
    protocols: Sequence[float] = (2.0, 1.0),
) -> list[Found]:
    """PING servos on ``port`` at each baud, in each protocol: a broadcast PING (2.0), or each of
    ``ids`` in turn (always in 1.0, which has no broadcast PING: IDs 0-253 one by one, a few
    seconds per baud). A servo answers only the protocol its firmware speaks, so each one found
    says which.

    Raises BusError when the port cannot be opened (missing, busy, baud rejected).
    """
    from robodance.backends.dynamixel.bus import DxlBus
    from robodance.backends.dynamixel.bus1 import DxlBus1

    found: list[Found] = []
    id_list = list(ids) if ids is not None else None
    for protocol in protocols:
        for baud in bauds:
            if on_baud is not None:
                on_baud(baud)
            bus = DxlBus1(port, baud, retries=1) if protocol == 1.0 else DxlBus(port, baud, retries=1)
            with bus:
                if id_list is None:
                    hits = bus.broadcast_ping()
                else:
                    hits = {}
                    for dxl_id in id_list:
                        r = bus.ping(dxl_id, retries=1)
                        if r is not None:
                            hits[dxl_id] = r
            found += [Found(i, baud, m, fw, protocol) for i, (m, fw) in sorted(hits.items())]
    return found


def draft_config(found: Sequence[Found], name: str) -> str:
    """A robot config (TOML) with one joint per servo found, every value to be checked marked.

    The joints are named ``joint_<id>``; limits are a cautious ±0.5 rad around the zero offset
    (2048, the middle of the servo's range) until ``robodance calibrate`` and a measurement say
    better. The baud is the one most servos answered at.
    """
    bauds = [f.baud for f in found]
    baud = max(set(bauds), key=bauds.count) if bauds else 1_000_000
    protos = [f.protocol for f in found]
    protocol = max(set(protos), key=protos.count) if protos else 2.0
    lines = [
        f"# Robot config drafted by `robodance scan` from {len(found)} servo(s) found at {baud} baud.",
        "# Check EVERY value before playing on hardware: rename the joints, measure the limits",
        "# (rad, as mounted), then run `robodance calibrate` to record zero_offset and direction.",
        "# See docs/robots.md for every key and docs/hardware.md for the bus settings.",
        "",
        "[robot]",
        f'name = "{name}"',
        'description = "drafted from a bus scan"',
        'stop_policy = "hold"      # "hold": torque stays on at the last pose; "relax": torque off',
        "control_rate = 100.0      # Hz",
        "servo_lag = 0.04          # s, command-to-motion lag (commands are sent this early)",
        "ramp_speed = 0.3          # rad/s, peak speed of the ease into the first pose",
        *(
            ["protocol = 1             # Dynamixel Protocol 1.0 (no Bus Watchdog: see docs/hardware.md)"]
            if protocol == 1.0
            else []
        ),
        "",
        "[bus]",
        f"baud = {baud}",
        *(
            []
            if protocol == 1.0
            else [
                "protocol = 2.0",
                "watchdog = 0.1            # s: servos stop when the host is silent this long",
            ]
        ),
        "return_delay = 0          # µs (play writes it to every servo)",
    ]
    for f in sorted(found, key=lambda f: f.id):
        spec = model_by_number(f.model_number)
        model = spec.name if spec else f"UNKNOWN-{f.model_number}"
        speed = round(0.8 * spec.no_load_speed, 2) if spec else 3.0
        torque = spec.stall_torque if spec else 1.0
        lines += [
            "",
            "[[joints]]",
            f'name = "joint_{f.id}"        # rename: what does servo {f.id} move?',
            f"servo_id = {f.id}",
            f'servo_model = "{model}"  # firmware {f.firmware}'
            + ("" if f.baud == baud else f"; found at {f.baud} baud, set it to {baud}"),
            "min = -0.5                # rad: MEASURE the real range of this joint",
            "max = 0.5                 # rad",
            f"max_speed = {speed}          # rad/s (80 % of the no-load speed)",
            "max_accel = 20.0          # rad/s²",
            f"max_torque = {torque}         # N·m (stall torque)",
            "direction = 1             # robodance calibrate sets this",
            f"zero_offset = {(spec.position_max + 1) // 2 if spec else 2048}        # ticks at 0 rad; "
            "robodance calibrate sets this",
        ]
    return "\n".join(lines) + "\n"

"""``robodance calibrate --jog``: calibration of servos that report no position (hobby servos
behind the RD-PWM12 board, firmware/README.md §3).

One joint at a time, torque on, the servo is moved by keys (left/right: one step; up/down: a
bigger/smaller step; Enter: this is it; q or Esc: stop, nothing written) to four places:

1. its zero (0 rad),
2. a known angle in its positive direction (``angle_deg``, default 45°),
3. its low end and 4. its high end: just before the horn binds or the servo buzzes (cheap servos
   often do at 500 or 2,500 µs).

From the pulse widths there the board's channel gets its pulse map (Pulse At Tick 0 (14) and
Pulse At Tick 4095 (16): tick 2048 at the zero, 4096 ticks per turn, whichever way the servo turns)
and its Min/Max Position Limit (48/52) at the two ends, Homing Offset (20) 0, all in the board's
EEPROM; the robot config gets ``zero_offset = 2048``, ``direction = 1`` and its ``min``/``max``
narrowed to the safe range (never widened). The pulses during the jog go through a map of
500 + 2000·tick/4095 µs and the board's hard 500..2,500 µs clamp.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from robodance.backends.dynamixel.bus import DxlBus
from robodance.backends.dynamixel.tables import ModelSpec, Reg
from robodance.errors import UsageError
from robodance.robot.config import RobotConfig

log = logging.getLogger(__name__)

__all__ = ["KEYS_HELP", "JogCalibration", "jog_calibrate", "key_name"]

#: Keys a stage takes before it gives up (a stuck key source never loops for ever).
MAX_KEYS_PER_STAGE = 5000
#: Fewer µs than this between the zero and the known angle is no move at all.
MIN_SPAN_US = 40.0
STEPS_US = (1.0, 5.0, 20.0, 100.0)
KEYS_HELP = "←/→ move, ↑/↓ bigger/smaller step, Enter: here, q: stop (nothing written)"
_JOG_P0, _JOG_P1 = 500, 2500  # the map during the jog: 500 µs at tick 0, 2500 µs at tick 4095


@dataclass(frozen=True)
class JogCalibration:
    """What the jog found for one joint, and what it stores."""

    name: str
    servo_id: int
    zero_us: float
    angle_us: float
    low_us: float
    high_us: float
    pulse_at_0: int
    pulse_at_4095: int
    min_ticks: int
    max_ticks: int
    lower: float  # rad: the joint's limits in the config after the jog
    upper: float


def key_name(raw: str) -> str:
    """Normalise a key press: arrows (ANSI escapes or a/d/w/s, +/-), Enter, q/Esc."""
    table = {
        "\x1b[D": "left", "\x1b[C": "right", "\x1b[A": "up", "\x1b[B": "down",
        "a": "left", "-": "left", "d": "right", "+": "right", "w": "up", "s": "down",
        "\r": "enter", "\n": "enter", "q": "quit", "\x1b": "quit", "\x03": "quit", "": "quit",
    }  # fmt: skip
    return table.get(raw, "other")


def _tick_of(us: float) -> int:
    """Goal Position giving ``us`` through the jog map."""
    return max(0, min(4095, round((us - _JOG_P0) * 4095 / (_JOG_P1 - _JOG_P0))))


def _us_of(tick: int) -> float:
    return _JOG_P0 + (_JOG_P1 - _JOG_P0) * tick / 4095


def jog_calibrate(
    bus: DxlBus,
    robot: RobotConfig,
    models: Sequence[ModelSpec],
    read_key: Callable[[], str],
    say: Callable[[str], None],
    *,
    joints: Sequence[str] | None = None,
    angle_deg: float = 45.0,
) -> list[JogCalibration]:
    """Jog-calibrate ``joints`` (default all) of ``robot`` on ``bus``; writes each channel's
    EEPROM as it is done. ``read_key`` returns one key (see :func:`key_name`); ``say`` shows a line.

    Raises UsageError when the user stops (that joint is put back as it was) or a joint's answers
    make no calibration (no move between zero and the angle, ends around the wrong way)."""
    if not 5.0 <= abs(angle_deg) <= 170.0:
        raise UsageError(f"--angle {angle_deg:g}: give a known angle of 5-170 degrees")
    chosen = [j for j in robot.joints if joints is None or j.name in joints]
    out = []
    for n, j in enumerate(chosen, 1):
        k = robot.index(j.name)
        spec = models[k]
        if Reg.PULSE_AT_TICK_0 not in spec:
            raise UsageError(
                f"{j.name} (servo {j.servo_id}) is a {spec.name}: jog calibration is for hobby servos on the "
                "RD-PWM12 board; calibrate a servo that reports its position with `robodance calibrate`"
            )
        say(f"[{n}/{len(chosen)}] {j.name} (servo {j.servo_id}): {KEYS_HELP}")
        out.append(_jog_joint(bus, robot, spec, k, read_key, say, angle_deg))
    return out


def _jog_joint(
    bus: DxlBus,
    robot: RobotConfig,
    spec: ModelSpec,
    k: int,
    read_key: Callable[[], str],
    say: Callable[[str], None],
    angle_deg: float,
) -> JogCalibration:
    j = robot.joints[k]
    dxl_id = j.servo_id
    regs = (Reg.PULSE_AT_TICK_0, Reg.PULSE_AT_TICK_4095, Reg.MIN_POSITION_LIMIT, Reg.MAX_POSITION_LIMIT)
    saved = {r: bus.read(dxl_id, spec[r]) for r in (*regs, Reg.HOMING_OFFSET)}
    bus.write(dxl_id, spec[Reg.TORQUE_ENABLE], 0)
    for reg, v in zip(regs, (_JOG_P0, _JOG_P1, 0, 4095), strict=True):
        bus.write(dxl_id, spec[reg], v)
    bus.write(dxl_id, spec[Reg.HOMING_OFFSET], 0)
    bus.write(dxl_id, spec[Reg.TORQUE_ENABLE], 1)
    state = {"us": 1500.0, "step": 2}
    bus.write(dxl_id, spec[Reg.GOAL_POSITION], _tick_of(state["us"]))

    def restore() -> None:
        bus.write(dxl_id, spec[Reg.TORQUE_ENABLE], 0)
        for reg, v in saved.items():
            bus.write(dxl_id, spec[reg], v)

    def stage(what: str) -> float:
        say(f"      move {j.name} to {what}, then Enter")
        for _ in range(MAX_KEYS_PER_STAGE):
            key = key_name(read_key())
            if key == "quit":
                restore()
                raise UsageError(f"calibration of {j.name} stopped: nothing written for it")
            if key == "enter":
                return _us_of(_tick_of(state["us"]))
            if key in ("left", "right"):
                step = STEPS_US[int(state["step"])]
                state["us"] = max(500.0, min(2500.0, state["us"] + (step if key == "right" else -step)))
                bus.write(dxl_id, spec[Reg.GOAL_POSITION], _tick_of(state["us"]))
            elif key == "up":
                state["step"] = min(len(STEPS_US) - 1, state["step"] + 1)
            elif key == "down":
                state["step"] = max(0, state["step"] - 1)
        restore()
        raise UsageError(
            f"calibration of {j.name}: no Enter after {MAX_KEYS_PER_STAGE} keys; nothing written"
        )

    try:
        zero = stage("its ZERO (0 rad)")
        for _try in range(3):
            angle = stage(f"{angle_deg:g}° from zero in its POSITIVE direction")
            if abs(angle - zero) >= MIN_SPAN_US:
                break
            say(f"      that is only {abs(angle - zero):.0f} µs from the zero; move it to {angle_deg:g}°")
        else:
            restore()
            raise UsageError(
                f"{j.name} did not move between the zero and {angle_deg:g}°: nothing written for it"
            )
        low = stage("its LOW end, just before it binds or buzzes")
        high = stage("its HIGH end, just before it binds or buzzes")
    except BaseException:
        bus.write(dxl_id, spec[Reg.TORQUE_ENABLE], 0)
        raise
    lo_us, hi_us = min(low, high), max(low, high)
    if not lo_us <= zero <= hi_us or not lo_us <= angle <= hi_us:
        restore()
        raise UsageError(
            f"{j.name}: the zero ({zero:.0f} µs) and {angle_deg:g}° ({angle:.0f} µs) must lie between the two ends "
            f"({lo_us:.0f}-{hi_us:.0f} µs): nothing written for it"
        )
    span = math.radians(angle_deg) * 4096 / (2 * math.pi)  # ticks from zero to the angle
    slope = (angle - zero) / span  # µs per tick, negative when the servo turns the other way
    p0, p1 = round(zero - slope * 2048), round(zero + slope * 2047)
    if not (-10000 <= p0 <= 10000 and -10000 <= p1 <= 10000):
        restore()
        raise UsageError(
            f"{j.name}: a pulse map of {p0}/{p1} µs is out of the board's range: nothing written"
        )
    ends = sorted(2048 + (u - zero) / slope for u in (lo_us, hi_us))
    tmin, tmax = max(0, math.ceil(ends[0] - 1e-6)), min(4095, math.floor(ends[1] + 1e-6))
    bus.write(dxl_id, spec[Reg.TORQUE_ENABLE], 0)
    for reg, v in zip(regs, (p0, p1, tmin, tmax), strict=True):
        bus.write(dxl_id, spec[reg], v)
    rad = 2 * math.pi / 4096
    lower, upper = max(j.min, (tmin - 2048) * rad), min(j.max, (tmax - 2048) * rad)
    say(
        f"      {j.name}: {p0}/{p1} µs at tick 0/4095, safe {lo_us:.0f}-{hi_us:.0f} µs = "
        f"{math.degrees((tmin - 2048) * rad):.0f}..{math.degrees((tmax - 2048) * rad):.0f}° (saved on the board)"
    )
    log.info("servo %d: pulse map %d/%d us, limits %d..%d", dxl_id, p0, p1, tmin, tmax)
    return JogCalibration(j.name, dxl_id, zero, angle, lo_us, hi_us, p0, p1, tmin, tmax, lower, upper)

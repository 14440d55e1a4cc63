"""``robodance doctor``: is this servo bus ready to dance?

Checks, each a :class:`Check` with a verdict and, when something is wrong, what to do:

* every configured ID answers, as the configured model (with its firmware);
* Hardware Error Status (70) is clear; input voltage within the model's recommended range and the
  servo's own limits; temperature well under its limit;
* Return Delay Time equals the config's (the factory 500 µs costs 7 ms per 14-servo Sync Read);
* the serial latency: Linux FTDI adapters (the U2D2 among them) hold incoming bytes up to their
  latency timer, 16 ms by default, before passing them on, so every read can cost 16 ms and a
  read-per-tick loop is capped at about 50-60 Hz. 1 ms fixes it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Literal

from robodance.backends.dynamixel.common import format_ids, latency_timer, no_servo_answered
from robodance.backends.dynamixel.protocol import HardwareError
from robodance.backends.dynamixel.protocol1 import Error1
from robodance.backends.dynamixel.tables import ModelSpec, Reg, load_model, model_by_number
from robodance.robot.config import RobotConfig

if TYPE_CHECKING:
    from robodance.backends.dynamixel.bus import DxlBus

__all__ = ["Check", "DoctorReport", "run_doctor"]

Verdict = Literal["ok", "warn", "fail"]


@dataclass(frozen=True)
class Check:
    """One line of the report."""

    what: str
    verdict: Verdict
    detail: str


@dataclass
class DoctorReport:
    """The checks in order, and ``hint``: one line on what the failures have in common (no servo
    at this baud, another robot's IDs, wrong models), printed once after the summary."""

    checks: list[Check] = field(default_factory=list)
    hint: str | None = None

    def add(self, what: str, verdict: Verdict, detail: str) -> None:
        self.checks.append(Check(what, verdict, detail))

    @property
    def healthy(self) -> bool:
        return all(c.verdict != "fail" for c in self.checks)

    @property
    def problems(self) -> list[Check]:
        return [c for c in self.checks if c.verdict != "ok"]


def run_doctor(
    robot: RobotConfig, port: str, *, baud: int | None = None, reboot: bool = False
) -> DoctorReport:
    """Check the bus of ``robot`` on ``port``, in the protocol its config names. Opens the port,
    moves nothing, writes nothing (except a REBOOT of servos with a hardware error when
    ``reboot``; Protocol 1.0 servos have none: the report says to power-cycle them)."""
    from robodance.backends.dynamixel.bus import DxlBus
    from robodance.backends.dynamixel.bus1 import DxlBus1

    one = robot.bus.protocol == 1
    rep = DoctorReport()
    lat = latency_timer(port)
    rep.add("serial latency", "warn" if lat.ms is not None and lat.ms > 2 else "ok", lat.advice())
    want_rdt = round(robot.bus.return_delay / 2)
    missing: list[int] = []
    wrong: list[int] = []
    others: list[int] = []
    with (DxlBus1 if one else DxlBus)(port, baud or robot.bus.baud) as bus:
        for j in robot.joints:
            label = f"servo {j.servo_id} ({j.name})"
            spec = load_model(j.servo_model)
            found = bus.ping(j.servo_id)
            if found is None:
                missing.append(j.servo_id)
                rep.add(
                    label,
                    "fail",
                    f"no answer on {bus.where()}: check its cable, power, ID and baud (robodance scan)",
                )
                continue
            number, fw = found
            if number != spec.number:
                wrong.append(j.servo_id)
                other = model_by_number(number)
                rep.add(
                    label, "fail",
                    f"answers as {other.name if other else f'model {number}'}, config says {spec.name}",
                )  # fmt: skip
                continue
            if one:  # no Hardware Error Status: the error bits of every status packet
                hw, describe = _faults1(bus, j.servo_id, spec), Error1.describe
            else:
                hw, describe = bus.read(j.servo_id, spec[Reg.HARDWARE_ERROR_STATUS]), HardwareError.describe
            if hw and reboot and one:
                rep.add(label, "fail", f"hardware error {describe(hw)} (0x{hw:02X}): Protocol 1.0 servos have no "
                                       "REBOOT; power-cycle it")  # fmt: skip
            elif hw and reboot:
                bus.reboot(j.servo_id)
                hw_after = bus.read(j.servo_id, spec[Reg.HARDWARE_ERROR_STATUS])
                rep.add(
                    label, "warn" if not hw_after else "fail",
                    f"hardware error {HardwareError.describe(hw)} (0x{hw:02X}) cleared by REBOOT"
                    if not hw_after else f"hardware error {HardwareError.describe(hw_after)} persists after REBOOT",
                )  # fmt: skip
                hw = hw_after
            volts = (
                bus.read(j.servo_id, spec[Reg.PRESENT_VOLTAGE if one else Reg.PRESENT_INPUT_VOLTAGE]) * 0.1
            )
            vmin = bus.read(j.servo_id, spec[Reg.MIN_VOLTAGE_LIMIT]) * 0.1
            vmax = bus.read(j.servo_id, spec[Reg.MAX_VOLTAGE_LIMIT]) * 0.1
            temp = bus.read(j.servo_id, spec[Reg.PRESENT_TEMPERATURE])
            tlim = bus.read(j.servo_id, spec[Reg.TEMPERATURE_LIMIT])
            rdt = bus.read(j.servo_id, spec[Reg.RETURN_DELAY_TIME])
            torque = bus.read(j.servo_id, spec[Reg.TORQUE_ENABLE])
            base = (
                f"{spec.name} firmware {fw}, {volts:.1f} V, {temp} °C"
                + (f", return delay {rdt * 2} µs" if rdt == want_rdt else "")  # else the WARN says it
                + f", torque {'on' if torque else 'off'}"
            )
            issues: list[tuple[Verdict, str]] = []
            if hw and not reboot:
                fix = "power-cycle it" if one else "power-cycle it or run doctor with --reboot"
                issues.append(("fail", f"hardware error: {describe(hw)} (0x{hw:02X}); {fix}"))
            if not vmin <= volts <= vmax:
                issues.append(
                    ("fail", f"input voltage {volts:.1f} V outside its limits {vmin:.1f}-{vmax:.1f} V")
                )
            elif abs(volts - spec.recommended_voltage) > 0.15 * spec.recommended_voltage:
                issues.append(("warn", f"input voltage {volts:.1f} V is far from the recommended "
                                       f"{spec.recommended_voltage:g} V for the {spec.name}"))  # fmt: skip
            if temp >= tlim - 10:
                issues.append(
                    ("warn" if temp < tlim else "fail", f"temperature {temp} °C near its limit {tlim} °C")
                )
            if rdt != want_rdt:
                # Each servo waits its Return Delay Time before it answers, so a Sync Read of every
                # servo waits n times that (e-Manual, X-series control table, address 9).
                n = len(robot.joints)
                issues.append(("warn", f"return delay {rdt * 2} µs, not the config's {robot.bus.return_delay} µs: "
                                       f"replies wait {n * rdt * 2 / 1000:.1f} ms per "
                                       f"{'round of reads' if one else 'Sync Read'} of the {n} servos; "
                                       "the next play writes the config's value"))  # fmt: skip
            if one:
                issues += _shutdown1(bus, j.servo_id, spec)
            if not issues:
                rep.add(label, "ok", base)
            else:
                worst: Verdict = "fail" if any(v == "fail" for v, _ in issues) else "warn"
                rep.add(label, worst, base + "; " + "; ".join(t for _, t in issues))
        if one:
            rep.add(
                "host stall", "warn",
                "Protocol 1.0 servos have no Bus Watchdog: if this computer stalls mid-dance they hold the last "
                "goal (torque limited to each joint's max_torque, speed to max_speed); keep the servo power "
                "switch at hand",
            )  # fmt: skip
        blind = [j for j in robot.joints if not load_model(j.servo_model).position_feedback]
        if blind:
            rep.add(
                "start pose", "warn",
                f"servos {_servos([j.servo_id for j in blind])} ({load_model(blind[0].servo_model).name}) report no "
                "position: after power-up the board does not know where they are; it keeps their pulses off until "
                "the first goal comes with torque on, then moves them slowly (about 0.5 rad/s) from where they last "
                "stopped; a joint moved by hand while off jumps back at the servo's own speed, so clear the robot's "
                "way before `play`",
            )  # fmt: skip
        if missing:
            # Who is on the bus at this baud instead: another robot's IDs, a servo left at ID 1.
            others = sorted(set(bus.broadcast_ping()) - {j.servo_id for j in robot.joints})
        rep.hint = _hint(robot, bus.where(), port, missing, wrong, others)
    return rep


def _hint(
    robot: RobotConfig, where: str, port: str, missing: list[int], wrong: list[int], others: list[int]
) -> str | None:
    """One line after the report: what the failed servos have in common, and what to run next."""
    ids = [j.servo_id for j in robot.joints]
    name = robot.path or robot.name
    scan = f"`robodance scan --port {port} --all-bauds`"
    also = f"; ID(s) {format_ids(others)}, not in {name}, answered" if others else ""
    parts: list[str] = []
    if missing and len(missing) == len(ids):
        if others:
            parts.append(
                f"none of the expected IDs {format_ids(ids)} answered on {where}, but ID(s) "
                f"{format_ids(others)} did: is --robot right? see every servo's ID and baud with {scan}"
            )
        else:
            parts.append(no_servo_answered(where, ids, port))
    elif missing:
        answered = [i for i in ids if i not in missing]
        parts.append(
            f"{_servos(missing)} did not answer on {where} (servos {format_ids(answered)} did{also}): "
            f"check {'their' if len(missing) > 1 else 'its'} cable and power, and ID and baud with {scan}"
        )
    if wrong:
        parts.append(
            f"{_servos(wrong)} {'answer' if len(wrong) > 1 else 'answers'} as another model than {name} "
            "says: is --robot right? else fix servo_model or the servo's ID"
        )
    return "; ".join(parts) or None


def _servos(ids: list[int]) -> str:
    return f"{'servos' if len(ids) > 1 else 'servo'} {format_ids(ids)}"


def _faults1(bus: DxlBus, dxl_id: int, spec: ModelSpec) -> int:
    """A Protocol 1.0 servo's fault bits now (input voltage, overheating, overload, ...): the
    error byte of its answer to a read (the servo repeats them in every status packet)."""
    from robodance.backends.dynamixel.bus1 import DxlBus1

    assert isinstance(bus, DxlBus1)
    bus.read(dxl_id, spec[Reg.PRESENT_POSITION])
    return bus.faults.get(dxl_id, 0)


def _shutdown1(bus: DxlBus, dxl_id: int, spec: ModelSpec) -> list[tuple[Verdict, str]]:
    """A warning where the servo would not turn its torque off on overload or overheating
    (Shutdown, address 18) or its torque is limited to nothing (Torque Limit, 34: 0 after a
    shutdown until written again)."""
    from robodance.backends.dynamixel.backend1 import SHUTDOWN_BITS

    out: list[tuple[Verdict, str]] = []
    shut = bus.read(dxl_id, spec[Reg.SHUTDOWN])
    if shut & SHUTDOWN_BITS != SHUTDOWN_BITS:
        out.append(("warn", f"Shutdown (18) is 0x{shut:02X}: it would not cut torque on "
                            f"{Error1.describe(SHUTDOWN_BITS & ~shut)}; the next play sets those bits"))  # fmt: skip
    if bus.read(dxl_id, spec[Reg.TORQUE_LIMIT]) == 0:
        out.append(("warn", "Torque Limit (34) is 0 (after a shutdown): it holds no torque until the next play "
                            "writes its limit"))  # fmt: skip
    return out

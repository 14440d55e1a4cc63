"""Draw firmware/docs/wiring.svg: an Arduino Uno/Nano with the RD-PWM12 firmware, twelve hobby
servos, their own supply, the common ground and the USB link (firmware/README.md §1).

    python firmware/docs/make_wiring.py [-o firmware/docs/wiring.svg]

Plain SVG written by hand (no plotting library), so the picture is the same byte for byte on any
machine; tests/firmware/test_docs.py checks the committed file is what this script writes.
"""

from __future__ import annotations

import argparse
from pathlib import Path

HERE = Path(__file__).resolve().parent
PINS = ["D2", "D3", "D4", "D5", "D6", "D7", "D8", "D9", "D10", "D11", "A0", "A1"]
SIGNAL, POWER, GROUND, LOGIC = "#e69500", "#d62728", "#222222", "#1f77b4"


def _text(x: float, y: float, s: str, size: int = 13, anchor: str = "start", weight: str = "normal") -> str:
    return (
        f'<text x="{x:g}" y="{y:g}" font-family="sans-serif" font-size="{size}" '
        f'text-anchor="{anchor}" font-weight="{weight}">{s}</text>'
    )


def _line(x1: float, y1: float, x2: float, y2: float, color: str, width: float = 2.5) -> str:
    return (
        f'<line x1="{x1:g}" y1="{y1:g}" x2="{x2:g}" y2="{y2:g}" stroke="{color}" stroke-width="{width:g}"/>'
    )


def _rect(x: float, y: float, w: float, h: float, fill: str, stroke: str = "#333") -> str:
    return (
        f'<rect x="{x:g}" y="{y:g}" width="{w:g}" height="{h:g}" rx="6" fill="{fill}" '
        f'stroke="{stroke}" stroke-width="1.5"/>'
    )


def svg() -> str:
    w, h = 900, 640
    out = [
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}">',
        f'<rect width="{w}" height="{h}" fill="white"/>',
        _text(w / 2, 30, "RD-PWM12: Arduino Uno / Nano + 12 hobby servos", 18, "middle", "bold"),
        # the Arduino
        _rect(90, 90, 230, 430, "#e8f1fb"),
        _text(205, 115, "Arduino Uno / Nano", 15, "middle", "bold"),
        _text(205, 133, "(ATmega328P, RD-PWM12 firmware)", 11, "middle"),
    ]
    # USB to the computer
    out += [
        _rect(10, 160, 60, 40, "#f4f4f4"),
        _text(40, 185, "USB", 12, "middle"),
        _line(70, 180, 90, 180, LOGIC, 4),
        _text(100, 175, "USB: logic 5 V + serial", 11),
        _text(100, 190, "(Uno: /dev/ttyACM0, Nano: /dev/ttyUSB0)", 10),
        _text(40, 225, "computer", 11, "middle"),
    ]
    # signal pins and servos
    top = 160
    for k, pin in enumerate(PINS):
        y = top + k * 28
        out.append(_text(300, y + 4, pin, 12, "end"))
        out.append(_line(320, y, 610, y, SIGNAL))
        out.append(_rect(610, y - 11, 150, 22, "#fff7e6"))
        out.append(_text(685, y + 4, f"servo ch {k} = ID {k + 1}", 11, "middle"))
    # servo supply and ground
    ys = [top + k * 28 for k in range(len(PINS))]
    out += [
        _line(785, ys[0], 785, ys[-1], POWER, 3),
        _line(805, ys[0], 805, ys[-1] + 80, GROUND, 3),
    ]
    for y in ys:
        out.append(_line(760, y - 4, 785, y - 4, POWER, 1.5))
        out.append(_line(760, y + 4, 805, y + 4, GROUND, 1.5))
    out += [
        _rect(720, 540, 160, 60, "#fdecec"),
        _text(800, 562, "servo supply 5-6 V", 12, "middle", "bold"),
        _text(800, 578, "(not the Arduino's 5 V pin)", 10, "middle"),
        _text(800, 592, "1000 µF across it", 10, "middle"),
        _line(785, ys[-1], 785, 540, POWER, 3),
        _text(776, ys[0] - 14, "V+", 11, "end"),
        _text(812, ys[0] - 14, "GND", 11),
    ]
    # common ground: Arduino GND to the servo ground
    gy = 500
    out += [
        _text(300, gy + 4, "GND", 12, "end"),
        _line(320, gy, 805, gy, GROUND, 3),
        _text(560, gy - 8, "common ground: Arduino GND = servo supply GND", 11, "middle", "bold"),
        _text(300, 470, "D12 DIR, D13 LED", 11, "end"),
    ]
    out += [
        _text(20, 560, "Orange/white = signal, red = V+, brown/black = GND.", 12),
        _text(20, 580, "Channels 0-5 and 6-11 start their pulses 10 ms apart.", 12),
        _text(20, 600, "Pulses stay off after power-up until the first goal with torque on.", 12),
        "</svg>",
    ]
    return "\n".join(out) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-o", "--output", type=Path, default=HERE / "wiring.svg")
    args = ap.parse_args()
    args.output.write_text(svg(), encoding="utf-8")


if __name__ == "__main__":
    main()

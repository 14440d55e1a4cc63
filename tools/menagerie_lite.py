#!/usr/bin/env python3
"""Make a "lite" MJCF from a model-collection MJCF whose meshes are not at hand.

The lite model keeps everything of the upstream file (body tree, joints and their axes and
ranges, inertials, defaults, actuators, equality constraints, contact excludes, sensors,
keyframes) **exactly**, and changes only what needs the mesh files:

* ``<mesh>`` assets and the compiler's ``meshdir`` are removed, and textures that come from
  files (``<texture file=...>``) with the materials that use them are replaced by plain
  materials of the same name;
* every geom that names a mesh becomes a primitive: in a body with exactly one child body, a
  capsule along the bone from the body's origin to the child's, stopping short of both ends by
  its radius plus :data:`GAP` (radius from the body's equivalent inertia box, within
  :data:`MIN_RADIUS`-:data:`MAX_RADIUS`); otherwise, in a body with an ``<inertial>``, the box
  with the same mass and principal moments at the inertial's ``pos``/``quat`` (half-sizes at most
  :data:`MAX_HALF`, or :data:`MAX_HALF_LEAF` in a body without children); in a body without one, the box that spans the body's origin and its child
  bodies' origins, padded by :data:`PAD`. Several mesh geoms of one class in one body become one
  primitive. The geom keeps its class, name, material, rgba, contype/conaffinity, group and
  friction attributes;
* a geom class default that sets ``type="mesh"`` sets ``type="box"`` instead.

Bodies with an explicit ``<inertial>`` take nothing from their geoms, so the lite model's masses
and inertias are the upstream ones (``tests/robot/test_third_party.py`` checks it).

Usage: ``python tools/menagerie_lite.py UPSTREAM.xml OUT.xml`` (``tests/robots/*/README.md`` say
which file was made from which).
"""

from __future__ import annotations

import argparse
import math
import sys
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Final

#: Padding (m) of the box of a body without an inertial.
PAD: Final[float] = 0.015
#: Smallest half-size (m) of a replacement box (a thin rod's inertia gives ~0 on one axis).
MIN_HALF: Final[float] = 0.004
#: Largest half-size (m) of a replacement box (some URDF exports carry placeholder inertias).
MAX_HALF: Final[float] = 0.06
#: ... and of a leaf body's box (fingers and jaws sit close to their siblings).
MAX_HALF_LEAF: Final[float] = 0.012
#: Radius bounds (m) of a replacement capsule, and its gap (m) to the joints at both ends.
MIN_RADIUS: Final[float] = 0.012
MAX_RADIUS: Final[float] = 0.035
GAP: Final[float] = 0.006

_KEEP_GEOM_ATTRS: Final = ("name", "class", "material", "rgba", "contype", "conaffinity", "group",
                           "friction", "condim", "priority", "solimp", "solref", "density")  # fmt: skip


def _floats(text: str | None, n: int, default: list[float]) -> list[float]:
    if text is None:
        return list(default)
    vals = [float(v) for v in text.split()]
    if len(vals) != n:
        raise ValueError(f"expected {n} numbers, got {text!r}")
    return vals


def _fmt(vals: list[float]) -> str:
    return " ".join(f"{v:.6g}" for v in vals)


def inertia_box(mass: float, diag: list[float]) -> list[float]:
    """Half-sizes of the uniform box with this mass and these principal moments."""
    ixx, iyy, izz = diag
    sq = [
        6.0 * (iyy + izz - ixx) / mass,
        6.0 * (ixx + izz - iyy) / mass,
        6.0 * (ixx + iyy - izz) / mass,
    ]
    return [max(MIN_HALF, 0.5 * math.sqrt(max(s, 0.0))) for s in sq]


def _shape_for_body(body: ET.Element) -> dict[str, str]:
    """Type, size, pos (and quat or fromto) of the primitive that stands in for ``body``'s meshes."""
    children = [_floats(c.get("pos"), 3, [0.0, 0.0, 0.0]) for c in body.findall("body")]
    inertial = body.find("inertial")
    box: list[float] | None = None
    if inertial is not None and inertial.get("diaginertia") is not None:
        box = inertia_box(
            float(inertial.get("mass", "1")), _floats(inertial.get("diaginertia"), 3, [0, 0, 0])
        )
    if len(children) == 1 and math.dist(children[0], [0.0, 0.0, 0.0]) > 0.02:
        # A link between two joints: a capsule along the bone, short of both ends so that it keeps
        # clear of its neighbours' capsules.
        end = children[0]
        length = math.dist(end, [0.0, 0.0, 0.0])
        radius = min(MAX_RADIUS, max(MIN_RADIUS, sorted(box)[1] if box else MIN_RADIUS))
        radius = min(radius, 0.25 * length)
        cut = (radius + GAP) / length
        a = [cut * v for v in end]
        b = [(1.0 - cut) * v for v in end]
        return {"type": "capsule", "size": _fmt([radius]), "fromto": _fmt(a + b)}
    if box is not None and inertial is not None:
        half = [min(MAX_HALF if children else MAX_HALF_LEAF, h) for h in box]
        out = {
            "type": "box",
            "size": _fmt(half),
            "pos": _fmt(_floats(inertial.get("pos"), 3, [0.0, 0.0, 0.0])),
        }
        if inertial.get("quat"):
            out["quat"] = _fmt(_floats(inertial.get("quat"), 4, [1.0, 0.0, 0.0, 0.0]))
        return out
    points = [[0.0, 0.0, 0.0], *children]
    lo = [min(p[i] for p in points) - PAD for i in range(3)]
    hi = [max(p[i] for p in points) + PAD for i in range(3)]
    half = [0.5 * (h - low) for low, h in zip(lo, hi, strict=True)]
    centre = [0.5 * (h + low) for low, h in zip(lo, hi, strict=True)]
    return {"type": "box", "size": _fmt(half), "pos": _fmt(centre)}


def lite(root: ET.Element) -> ET.Element:
    """The lite version of a parsed MJCF (modified in place and returned)."""
    compiler = root.find("compiler")
    if compiler is not None:
        for key in ("meshdir", "texturedir"):
            compiler.attrib.pop(key, None)
    file_textures: set[str] = set()
    for asset in root.findall("asset"):
        for child in list(asset):
            if child.tag == "mesh":
                asset.remove(child)
            elif child.tag == "texture" and child.get("file"):
                name = child.get("name") or Path(child.get("file", "")).stem
                file_textures.add(name)
                asset.remove(child)
        for mat in asset.findall("material"):
            if mat.get("texture") in file_textures:
                del mat.attrib["texture"]
                mat.set("rgba", mat.get("rgba", "0.15 0.15 0.15 1"))
    for default in root.iter("default"):
        for g in default.findall("geom"):
            if g.get("type") == "mesh":
                g.set("type", "box")
        for m in default.findall("mesh"):
            default.remove(m)
    for body in root.iter("body"):
        seen: set[tuple[str, ...]] = set()
        for g in list(body):
            if g.tag != "geom" or g.get("mesh") is None:
                continue
            new = ET.Element("geom")
            for key in _KEEP_GEOM_ATTRS:
                if key in g.attrib:
                    new.set(key, g.attrib[key])
            for key, value in _shape_for_body(body).items():
                new.set(key, value)
            key = tuple(sorted((k, v) for k, v in new.attrib.items() if k != "name"))
            index = list(body).index(g)
            body.remove(g)
            if key in seen and "name" not in new.attrib:
                continue
            seen.add(key)
            body.insert(index, new)
    return root


def convert(src: Path, dst: Path) -> None:
    tree = ET.parse(src)
    root = lite(tree.getroot())
    ET.indent(root, space="  ")
    note = ET.Comment(
        f" Generated by tools/menagerie_lite.py from upstream/{src.name}: mesh geoms replaced by boxes, "
        "everything else unchanged. Do not edit; regenerate. "
    )
    root.insert(0, note)
    dst.write_text(ET.tostring(root, encoding="unicode") + "\n", encoding="utf-8")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    p.add_argument("src", type=Path, help="upstream MJCF")
    p.add_argument("dst", type=Path, help="lite MJCF to write")
    a = p.parse_args(argv)
    convert(a.src, a.dst)
    return 0


if __name__ == "__main__":
    sys.exit(main())

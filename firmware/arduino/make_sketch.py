"""The Arduino IDE sketch folder of RD-PWM12, generated from the firmware's own sources.

The IDE compiles every .c beside ``<folder>/<folder>.ino``, flat, while the firmware keeps its
sources in ``core/`` and ``hal/avr/``. So only the .ino is in git (``arduino/rdpwm12/``); the
folder is built from the sources and zipped for a release, never copied by hand:

    python firmware/arduino/make_sketch.py folder OUT_DIR INO SOURCE...   the sketch folder OUT_DIR
    python firmware/arduino/make_sketch.py zip OUT_DIR ZIP                 OUT_DIR as ZIP (rdpwm12/...)
    python firmware/arduino/make_sketch.py check OUT_DIR ZIP               ZIP holds exactly OUT_DIR

``make -C firmware arduino`` runs ``folder`` (into build/arduino/rdpwm12/), ``make release`` also
``zip`` (release/rdpwm12-arduino.zip), ``make release-check`` (in ``make test``) ``check``. The
zip has fixed dates and modes and sorted names, so the same sources give the same archive.
"""

from __future__ import annotations

import argparse
import shutil
import sys
import zipfile
from pathlib import Path

# 1980-01-01, the earliest date a zip can hold: the archive does not change with file times.
_EPOCH = (1980, 1, 1, 0, 0, 0)


def build_folder(out: Path, ino: Path, sources: list[Path]) -> None:
    """Write the sketch folder ``out`` (named like the .ino) afresh: the .ino and every source, flat."""
    if out.name != ino.stem:
        sys.exit(f"the IDE wants <folder>/<folder>.ino: {out.name}/ cannot hold {ino.name}")
    names = [p.name for p in sources]
    clash = sorted({n for n in names if names.count(n) > 1})
    if clash:
        sys.exit(f"two sources share a name, a flat sketch folder cannot hold both: {', '.join(clash)}")
    tmp = out.with_name(out.name + ".tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    for p in [ino, *sources]:
        shutil.copyfile(p, tmp / p.name)
    shutil.rmtree(out, ignore_errors=True)
    tmp.rename(out)


def _members(folder: Path) -> dict[str, bytes]:
    return {f"{folder.name}/{p.name}": p.read_bytes() for p in sorted(folder.iterdir()) if p.is_file()}


def write_zip(folder: Path, archive: Path) -> None:
    """Zip ``folder`` as ``<folder name>/<file>`` entries, reproducibly."""
    tmp = archive.with_name(archive.name + ".tmp")
    with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_DEFLATED, compresslevel=9) as z:
        for name, data in _members(folder).items():
            info = zipfile.ZipInfo(name, date_time=_EPOCH)
            info.external_attr = 0o644 << 16
            info.compress_type = zipfile.ZIP_DEFLATED
            z.writestr(info, data)
    tmp.replace(archive)


def check_zip(folder: Path, archive: Path) -> list[str]:
    """What differs between ``archive`` and ``folder`` (empty when the zip is that folder)."""
    if not archive.is_file():
        return [f"{archive} is missing"]
    with zipfile.ZipFile(archive) as z:
        have = {n: z.read(n) for n in z.namelist()}
    want = _members(folder)
    problems = [f"{archive} lacks {n}" for n in sorted(want.keys() - have.keys())]
    problems += [f"{archive} has {n}, which the sources do not" for n in sorted(have.keys() - want.keys())]
    problems += [f"{archive}: {n} differs" for n in sorted(want.keys() & have.keys()) if want[n] != have[n]]
    return problems


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="cmd", required=True)
    f = sub.add_parser("folder")
    f.add_argument("out", type=Path)
    f.add_argument("ino", type=Path)
    f.add_argument("sources", type=Path, nargs="+")
    for name in ("zip", "check"):
        p = sub.add_parser(name)
        p.add_argument("out", type=Path)
        p.add_argument("archive", type=Path)
    a = ap.parse_args()
    if a.cmd == "folder":
        build_folder(a.out, a.ino, a.sources)
    elif a.cmd == "zip":
        write_zip(a.out, a.archive)
    else:
        problems = check_zip(a.out, a.archive)
        if problems:
            sys.exit("\n".join([*problems, "run make -C firmware release"]))


if __name__ == "__main__":
    main()

"""``robodance poses``: import, export, inspect, clean and look at pose sequences.

  robodance poses import SRC -o OUT.npz     OpenPose JSON folder or BVH -> pose file
  robodance poses export IN.npz --openpose DIR
  robodance poses info FILE                 frames, fps, coverage per keypoint, labels
  robodance poses clean IN -o OUT.npz       threshold, outliers, gaps, smoothing, ...
  robodance poses show FILE [-o anim.mp4]   stick-figure animation (MP4 or GIF)

See docs/poses.md for a walk-through and docs/formats.md for the pose file format.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
from pathlib import Path
from typing import Any

from robodance.cli.parsing import Commands
from robodance.errors import OutputError, UsageError
from robodance.limits import FILTER_WINDOW, FPS, count_arg, finite_arg, fraction_arg, positive_arg

log = logging.getLogger(__name__)

DEFAULT_SHOW_SIZE = "480x480"


# -- argument types -----------------------------------------------------------------------------


def _size(text: str) -> tuple[int, int]:
    from robodance.pose.render import parse_size

    try:
        return parse_size(text)
    except UsageError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


# -- registration -------------------------------------------------------------------------------


def register(cmds: Commands) -> None:
    """Add ``robodance poses ...``."""
    p = cmds.command("poses", "import, export, inspect, clean and show pose sequences", __doc__)
    actions = cmds.nested(p, "poses_command", "ACTION", required=True)

    # import
    imp = actions.command(
        "import",
        "OpenPose JSON folder or BVH -> pose file (.npz)",
        "Import OpenPose JSON (a folder of *_keypoints.json) or BVH motion capture into "
        "the pose format. A folder of several BVH files (or OpenPose folders) needs -o a folder.",
    )
    imp.add_argument("src", type=Path, help="OpenPose folder, .bvh file, or a folder of them")
    imp.add_argument("-o", "--output", type=Path, required=True, help="output .npz (or a folder for many)")
    imp.add_argument("--format", choices=("openpose", "bvh"), help="input format (default: detected)")
    imp.add_argument(
        "--fps",
        type=FPS.arg("--fps"),
        help="OpenPose: the video's frame rate (default 30); BVH: resample to this rate (default: the file's)",
    )
    op = imp.add_argument_group("OpenPose")
    op.add_argument(
        "--skeleton", choices=("coco18", "body25"), help="body model (default: from the value count)"
    )
    op.add_argument("--image-size", type=_size, metavar="WxH", help="video frame size (default: inferred)")
    op.add_argument(
        "--people",
        type=_people,
        metavar="all|N",
        help="keep every dancer (all) or the N most prominent, each tracked through crossings and "
        "exits, one pose file each in the -o folder (default: the main dancer only)",
    )
    bv = imp.add_argument_group("BVH")
    bv.add_argument(
        "--joint-map", help="auto (default), kinect, cmu, daz, genesis, or a .json/.toml map file"
    )
    bv.add_argument(
        "--sides",
        choices=("auto", "as-is", "swap"),
        help="left/right labels: auto (default) swaps them when the anatomy says they are mirrored "
        "(knees, feet, elbows bending the wrong way); as-is trusts them; swap always swaps",
    )
    bv.add_argument("--view", choices=("front", "left", "right", "back"), help="camera side (default front)")
    bv.add_argument("--yaw", type=finite_arg, help="camera yaw in degrees from the front (+: dancer's left)")
    bv.add_argument("--pitch", type=finite_arg, help="camera elevation in degrees (+: from above)")
    bv.add_argument("--distance", type=positive_arg, help="camera distance in m (default 4)")
    bv.add_argument("--focal", type=positive_arg, help="focal length in px (default: fit the dancer)")
    bv.add_argument("--projection", choices=("perspective", "orthographic"), help="default perspective")
    bv.add_argument("--units", help="BVH length unit: auto (default), m, cm, mm, in, cmu")
    bv.add_argument("--up", choices=("x", "y", "z"), help="world up axis of the BVH (default y)")
    bv.add_argument(
        "--size", type=_size, metavar="WxH", help="image size of the projection (default 640x480)"
    )
    imp.set_defaults(func=cmd_import)

    # export
    exp = actions.command("export", "pose file -> OpenPose JSON folder", cmd_export.__doc__)
    exp.add_argument("input", type=Path, help="pose file (.npz)")
    exp.add_argument("--openpose", type=Path, required=True, metavar="DIR", help="output folder")
    exp.set_defaults(func=cmd_export)

    # info
    inf = actions.command("info", "frames, fps, coverage per keypoint", cmd_info.__doc__)
    inf.add_argument("file", type=Path, help="pose file, BVH, OpenPose folder, or a folder of them")
    inf.add_argument("--json", action="store_true", help="print JSON instead of a table")
    inf.set_defaults(func=cmd_info)

    # clean
    cl = actions.command(
        "clean",
        "threshold, outliers, gap filling, smoothing, normalisation, resampling",
        "Clean a pose sequence. Steps run in this order: confidence threshold, outlier "
        "rejection, gap filling, smoothing, normalisation, resampling (see docs/poses.md).",
    )
    cl.add_argument(
        "input", type=Path, help="pose file (or anything `poses info` reads that holds one sequence)"
    )
    cl.add_argument("-o", "--output", type=Path, required=True, help="output pose file (.npz)")
    cl.add_argument("--min-confidence", type=fraction_arg, default=0.1,
                    help="points below this confidence are missing (default %(default)s; 0: off)")  # fmt: skip
    cl.add_argument("--no-outliers", action="store_true", help="skip outlier rejection")
    cl.add_argument("--outlier-window", type=int, default=5,
                    help="running-median window, odd frames (default %(default)s)")  # fmt: skip
    cl.add_argument("--outlier-deviation", type=positive_arg, default=0.5,
                    help="outlier distance from the running median, torso lengths (default %(default)s)")  # fmt: skip
    cl.add_argument("--max-gap", type=count_arg, default=5,
                    help="fill gaps up to this many frames (default %(default)s; 0: off)")  # fmt: skip
    cl.add_argument("--interpolation", choices=("linear", "cubic"), default="linear",
                    help="gap filling (default %(default)s)")  # fmt: skip
    cl.add_argument("--smooth", choices=("one-euro", "savgol", "none"), default="one-euro",
                    help="smoother (default %(default)s)")  # fmt: skip
    cl.add_argument("--min-cutoff", type=positive_arg, default=1.0,
                    help="One-Euro cutoff at rest, Hz (default %(default)s)")  # fmt: skip
    cl.add_argument("--beta", type=float, default=1.0,
                    help="One-Euro speed coefficient, Hz per torso length/s (default %(default)s)")  # fmt: skip
    cl.add_argument(
        "--savgol-window", type=int, default=9, help="Savitzky-Golay window, odd frames (default %(default)s)"
    )
    cl.add_argument(
        "--savgol-order", type=int, default=2, help="Savitzky-Golay polynomial order (default %(default)s)"
    )
    norm = cl.add_mutually_exclusive_group()
    norm.add_argument(
        "--normalize", action="store_true", help="body-normalise (neck origin, y up, torso = 1)"
    )
    norm.add_argument(
        "--denormalize",
        action="store_true",
        help="back to image pixels with the recorded scale (the neck stays at its median position)",
    )
    cl.add_argument("--fps", type=FPS.arg("--fps"), help=f"resample to this frame rate ({FPS.describe()})")
    cl.set_defaults(func=cmd_clean)

    # show
    sh = actions.command("show", "stick-figure animation to MP4 or GIF", cmd_show.__doc__)
    sh.add_argument(
        "file", type=Path, help="pose file (or anything `poses info` reads that holds one sequence)"
    )
    sh.add_argument(
        "-o", "--output", type=Path,
        help="output .mp4 or .gif (default: <name>.mp4 here, never replacing a file there without --overwrite)",
    )  # fmt: skip
    sh.add_argument(
        "--overwrite", action="store_true", help="let the default <name>.mp4 replace an existing file"
    )
    sh.add_argument("--fps", type=FPS.arg("--fps"), help="video frame rate (default: the sequence's)")
    sh.add_argument(
        "--size",
        type=_size,
        default=DEFAULT_SHOW_SIZE,
        metavar="WxH",
        help="video size (default %(default)s)",
    )
    sh.add_argument("--fit", choices=("sequence", "image"), default="sequence",
                    help="frame the whole sequence (default) or show the source image area")  # fmt: skip
    sh.add_argument("--no-captions", action="store_true", help="do not print the time on the frames")
    sh.add_argument("--view", default="front", metavar="VIEWS",
                    help="front, three-quarter, side (from the dancer's left), or several as rows, e.g. front,side; "
                         "a view other than front needs 3-D keypoints (BVH imports have them)")  # fmt: skip
    sh.set_defaults(func=cmd_show)


# -- commands -----------------------------------------------------------------------------------


def _summary(seq: Any) -> str:
    present = float((seq.confidence > 0).mean() * 100) if seq.num_frames else 0.0
    return (
        f"{seq.num_frames} frames, {seq.fps:g} fps, {seq.duration:.2f} s, {present:.1f}% of keypoints present"
    )


def cmd_import(args: argparse.Namespace) -> int:
    """Import OpenPose or BVH."""
    from robodance.io import atomic_dir, check_output_path
    from robodance.pose.loaders import detect_format, load_sequences
    from robodance.pose.sequence import save_poses

    kind, items = detect_format(args.src, args.format)
    if kind == "npz":
        raise UsageError(f"{args.src}: is already a pose file (.npz); nothing to import")
    bvh_flags = (
        "joint_map",
        "view",
        "yaw",
        "pitch",
        "distance",
        "focal",
        "projection",
        "units",
        "up",
        "size",
        "sides",
    )
    op_flags = ("skeleton", "image_size", "people")
    wrong = [f for f in (op_flags if kind == "bvh" else bvh_flags) if getattr(args, f) is not None]
    if wrong:
        flags = ", ".join("--" + f.replace("_", "-") for f in wrong)
        raise UsageError(f"{args.src}: {flags} do not apply to {kind} input")
    if args.view is not None and args.yaw is not None:
        raise UsageError("give --view or --yaw, not both")
    out: Path = args.output
    if args.people is not None:
        return _import_people(args, items)
    many = len(items) > 1
    if many and out.suffix.lower() == ".npz":
        raise UsageError(f"{args.src}: holds {len(items)} sequences; give -o a folder, not a .npz file")
    if not many and out.suffix.lower() != ".npz":
        raise OutputError(f"{out}: output pose file must end in .npz")
    check_output_path(out, inputs=[args.src], allow_dir=many)

    options: dict[str, Any] = {"fps": args.fps}
    if kind == "bvh":
        from robodance.pose.camera import Camera

        cam_args = {
            k: v
            for k, v in (
                ("pitch", args.pitch),
                ("distance", args.distance),
                ("focal", args.focal),
                ("projection", args.projection),
                ("image_size", args.size),
                ("yaw", args.yaw),
            )
            if v is not None
        }
        options.update(
            camera=Camera(**cam_args),
            view=args.view,
            joint_map=args.joint_map,
            units=args.units,
            up=args.up,
            sides=args.sides,
        )
    else:
        options.update(skeleton=args.skeleton, image_size=args.image_size)
    seqs = load_sequences(args.src, format=kind, **options)
    if not many:
        save_poses(out, seqs[0], inputs=(args.src,))
        print(f"wrote {out} ({_summary(seqs[0])})")
        return 0
    names = [Path(it).stem if Path(it).is_file() else Path(it).name for it in items]
    with atomic_dir(out, inputs=[args.src]) as tmp:
        for name, seq in zip(names, seqs, strict=True):
            save_poses(tmp / f"{name}.npz", seq)
    total = sum(s.num_frames for s in seqs)
    print(f"wrote {len(seqs)} pose files to {out}/ ({total} frames in all)")
    return 0


def _people(text: str) -> int:
    """``all`` -> 0 (everybody), else a whole number >= 1."""
    if text.strip().lower() == "all":
        return 0
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected 'all' or a whole number >= 1, got {text!r}") from None
    if n < 1:
        raise argparse.ArgumentTypeError(f"expected 'all' or a whole number >= 1, got {text!r}")
    return n


def _import_people(args: argparse.Namespace, items: list[Any]) -> int:
    """``poses import --people``: one pose file per dancer, ``dancer-<rank>.npz`` in a folder."""
    from robodance.io import atomic_dir, check_output_path
    from robodance.pose.people import read_openpose_people
    from robodance.pose.sequence import save_poses

    out: Path = args.output
    if len(items) > 1:
        raise UsageError(
            f"{args.src}: --people reads one OpenPose folder at a time; give it one video's folder"
        )
    if out.suffix.lower() == ".npz":
        raise UsageError(
            f"{out}: --people writes one pose file per dancer; give -o a folder, not a .npz file"
        )
    check_output_path(out, inputs=[args.src], allow_dir=True)
    seqs = read_openpose_people(
        args.src, people=args.people or None, skeleton=args.skeleton, image_size=args.image_size, fps=args.fps
    )
    with atomic_dir(out, inputs=[args.src]) as tmp:
        for seq in seqs:
            save_poses(tmp / f"dancer-{seq.metadata['openpose']['person']['rank']}.npz", seq)
    for seq in seqs:
        p = seq.metadata["openpose"]["person"]
        print(f"dancer-{p['rank']}.npz: seen in {p['frames']} of {seq.num_frames} frames")
    print(f"wrote {len(seqs)} pose files to {out}/")
    return 0


def cmd_export(args: argparse.Namespace) -> int:
    """Export a pose file as OpenPose JSON: one ``<name>_<frame>_keypoints.json`` per frame (COCO-18)
    plus a robodance.json sidecar with fps, image size, labels and metadata."""
    from robodance.io import check_output_path
    from robodance.pose.openpose import write_openpose
    from robodance.pose.sequence import load_poses

    seq = load_poses(args.input)
    check_output_path(args.openpose, inputs=[args.input], allow_dir=True)
    write_openpose(seq, args.openpose, stem=args.input.stem)
    print(f"wrote {seq.num_frames} OpenPose frames to {args.openpose}/")
    return 0


def _anatomy(seq: Any) -> dict[str, Any] | None:
    if seq.keypoints_3d is None:
        return None
    from robodance.pose.anatomy import sequence_anatomy

    rep, facing = sequence_anatomy(seq.keypoints_3d, seq.confidence)
    return {**rep.as_dict(), "facing_camera": facing, "summary": rep.describe()}


def _info_dict(path: str, seq: Any) -> dict[str, Any]:
    import numpy as np

    from robodance.pose.skeleton import KEYPOINT_NAMES, UPPER_BODY

    conf = seq.confidence
    present = conf > 0
    cov = present.mean(axis=0) if seq.num_frames else np.zeros(len(KEYPOINT_NAMES))
    mean_conf = [
        float(conf[present[:, k], k].mean()) if present[:, k].any() else 0.0
        for k in range(len(KEYPOINT_NAMES))
    ]
    labels: dict[str, Any] = {}
    for name, arr in seq.labels.items():
        d: dict[str, Any] = {"dtype": str(arr.dtype)}
        if arr.dtype.kind in "iub":
            d["values"] = sorted(int(v) for v in np.unique(arr))[:50]
            names = seq.metadata.get(f"{name}_names")
            if isinstance(names, list):
                d["names"] = [str(names[v]) if 0 <= v < len(names) else str(v) for v in d["values"]]
        elif arr.dtype.kind == "f" and arr.size:
            d["range"] = [float(arr.min()), float(arr.max())]
        else:
            d["distinct"] = int(np.unique(arr).size)
        labels[name] = d
    return {
        "file": path,
        "frames": seq.num_frames,
        "fps": seq.fps,
        "duration_s": seq.duration,
        "frame": seq.frame,
        "image_size": list(seq.image_size) if seq.image_size else None,
        "keypoints_3d": seq.keypoints_3d is not None,
        "anatomy": _anatomy(seq),
        "coverage": {n: float(cov[k]) for k, n in enumerate(KEYPOINT_NAMES)},
        "mean_confidence": {n: mean_conf[k] for k, n in enumerate(KEYPOINT_NAMES)},
        "upper_body_coverage": float(cov[list(UPPER_BODY)].mean()),
        "frames_with_nobody": int((~present.any(axis=1)).sum()),
        "labels": labels,
        "metadata": seq.metadata,
    }


def _print_info(d: dict[str, Any]) -> None:
    print(d["file"])
    print(f"  frames        {d['frames']} ({d['duration_s']:.2f} s at {d['fps']:g} fps)")
    frame = d["frame"]
    if d["image_size"]:
        frame += f", image {d['image_size'][0]}x{d['image_size'][1]} px"
    print(f"  frame         {frame}")
    print(f"  3-D points    {'yes (m, camera frame)' if d['keypoints_3d'] else 'no'}")
    if d.get("anatomy"):
        a = d["anatomy"]
        facing = a["facing_camera"]
        where = "no shoulders or hips" if facing is None else (
            "faces the camera" if facing > 0.3 else "faces away from the camera" if facing < -0.3 else "side-on"
        )  # fmt: skip
        sides = {
            True: "left/right look MIRRORED",
            False: "left/right agree with the body",
            None: "sides undecided",
        }
        print(f"  anatomy       {where}, {sides[a['mirrored']]} ({a['summary']})")
    print(f"  empty frames  {d['frames_with_nobody']}")
    if d["labels"]:
        parts = []
        for name, lab in d["labels"].items():
            if "names" in lab:
                parts.append(f"{name} ({lab['dtype']}: {', '.join(lab['names'])})")
            elif "values" in lab:
                parts.append(f"{name} ({lab['dtype']}, {len(lab['values'])} values)")
            elif "range" in lab:
                parts.append(f"{name} ({lab['dtype']}, {lab['range'][0]:g}..{lab['range'][1]:g})")
            else:
                parts.append(f"{name} ({lab['dtype']}, {lab['distinct']} distinct)")
        print(f"  labels        {', '.join(parts)}")
    else:
        print("  labels        none")
    meta = d["metadata"]
    if meta:
        text = json.dumps(meta, separators=(", ", ": "))
        print(f"  metadata      {text if len(text) <= 300 else text[:297] + '...'}")
    print(f"  upper body    {d['upper_body_coverage'] * 100:.1f}% present")
    print("  keypoint      present  mean conf")
    for name, c in d["coverage"].items():
        print(f"  {name:<12} {c * 100:7.1f}%  {d['mean_confidence'][name]:9.2f}")


def cmd_info(args: argparse.Namespace) -> int:
    """Show a summary of pose data: frames, fps, duration, coordinate frame and image size,
    coverage (share of frames where the keypoint is present) and mean confidence per keypoint,
    labels and metadata. Works on pose files, BVH, OpenPose folders and folders of them."""
    from robodance.pose.loaders import detect_format, load_sequences

    _kind, items = detect_format(args.file)
    seqs = load_sequences(args.file)
    dicts = [_info_dict(str(it), s) for it, s in zip(items, seqs, strict=True)]
    if args.json:
        print(json.dumps(dicts[0] if len(dicts) == 1 else dicts, indent=1))
        return 0
    for i, d in enumerate(dicts):
        if i:
            print()
        _print_info(d)
    return 0


def cmd_clean(args: argparse.Namespace) -> int:
    """Clean a pose sequence."""
    from robodance.io import check_output_path
    from robodance.pose.clean import clean
    from robodance.pose.loaders import load_sequence
    from robodance.pose.sequence import save_poses

    if args.output.suffix.lower() != ".npz":
        raise OutputError(f"{args.output}: output pose file must end in .npz")
    check_output_path(args.output, inputs=[args.input])
    FILTER_WINDOW.check(args.outlier_window, "--outlier-window")
    FILTER_WINDOW.check(args.savgol_window, "--savgol-window")
    seq = load_sequence(args.input)
    out = clean(
        seq,
        min_confidence=args.min_confidence,
        outliers=not args.no_outliers,
        outlier_window=args.outlier_window,
        outlier_deviation=args.outlier_deviation,
        max_gap=args.max_gap,
        interpolation=args.interpolation,
        smoother=args.smooth,
        min_cutoff=args.min_cutoff,
        beta=args.beta,
        savgol_window=args.savgol_window,
        savgol_order=args.savgol_order,
        normalize_body=args.normalize,
        fps=args.fps,
    )
    if args.denormalize:
        from robodance.pose.clean import denormalize

        out = denormalize(out)
    save_poses(args.output, out, inputs=(args.input,))
    before = float((seq.confidence > 0).mean() * 100) if seq.num_frames else 0.0
    print(f"wrote {args.output} ({_summary(out)}; was {before:.1f}%)")
    return 0


def _display() -> bool:
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def cmd_show(args: argparse.Namespace) -> int:
    """Draw a pose sequence as a stick figure and write the animation to an MP4 or GIF file
    (the dancer's right side warm, left side cool). The file is always written; a display is not
    needed."""
    from robodance.io import check_output_path
    from robodance.pose.loaders import load_sequence
    from robodance.pose.render import View, render_video
    from robodance.video import VIDEO_SUFFIXES

    out: Path = args.output or Path(f"{args.file.stem if args.file.suffix else args.file.name}.mp4")
    if out.suffix.lower() not in VIDEO_SUFFIXES:
        raise OutputError(
            f"{out}: unknown video type {out.suffix or '(none)'!r}; valid: {', '.join(VIDEO_SUFFIXES)}"
        )
    check_output_path(out, inputs=[args.file])
    if args.output is None and (out.exists() or out.is_symlink()) and not args.overwrite:
        # The default name is often the dance's source video, sitting next to its poses.
        raise OutputError(
            f"{out}: exists (the default output name of {args.file.name}; it may be the source video); "
            "give -o another.mp4, or add --overwrite to replace it"
        )
    from robodance.pose.views import parse_views

    views = parse_views(args.view)
    seq = load_sequence(args.file)
    if seq.num_frames == 0:
        raise UsageError(f"{args.file}: has no frames to show")
    if views != ("front",) and seq.keypoints_3d is None:
        raise UsageError(
            f"{args.file}: --view {args.view} needs 3-D keypoints, and this sequence has only 2-D "
            "(import BVH motion capture for 3-D); leave out --view"
        )
    if views != ("front",) and args.fit == "image":
        raise UsageError(
            "--fit image shows the source image, which is the front view; leave out --view or --fit"
        )
    view = None
    if args.fit == "image":
        if seq.frame != "pixels" or seq.image_size is None:
            raise UsageError(f"{args.file}: --fit image needs a sequence in image pixels")
        view = View.image(seq.image_size, args.size)
    render_video(seq, out, size=args.size, fps=args.fps, view=view, captions=not args.no_captions,
                 inputs=(args.file,), views=views)  # fmt: skip
    fps = args.fps or seq.fps
    where = "" if _display() else " (no display here: copy it to a machine with a video player)"
    size = f"{args.size[0]}x{args.size[1] * len(views)}"
    print(f"wrote {out} ({size}, {fps:g} fps, {seq.duration:.1f} s){where}")
    return 0

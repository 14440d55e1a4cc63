"""Draw docs/img/arm_mode.png: how a single robot arm follows a dancer's arm (arm mode).

    python tools/make_arm_mode_figure.py [-o docs/img/arm_mode.png]

Three frames of a procedural corpus dance (no shared data): the dancer's stick figure with the
followed arm drawn thick, and beside it the Trossen WX250s test arm (``tests/robots``) at the
retargeted pose, in the front view the accuracy metric uses, turned upside down as
``arm_mount = "upright"`` compares it; each panel says which joints follow which bone.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    ap.add_argument("-o", "--output", type=Path, default=REPO / "docs" / "img" / "arm_mode.png")
    a = ap.parse_args()
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from robodance.pose.corpus import synthesize
    from robodance.pose.skeleton import index_of
    from robodance.retarget import forward_keypoints, load_model, retarget_poses
    from robodance.retarget.lifting import body_plane
    from robodance.robot.config import load_robot

    cfg = load_robot(REPO / "tests" / "robots" / "trossen_wx250s" / "wx250s.toml")
    rm = load_model(cfg)
    (poses,) = synthesize(0.4, 0)
    chor = retarget_poses(poses, cfg, model=rm, verify=False)
    back = forward_keypoints(cfg, chor.positions, poses.fps, model=rm)
    side = "r" if chor.source["followed_arm"] == "right_arm" else "l"
    dancer = body_plane(poses, mirror=bool(chor.source["mirrored"]))
    standing = body_plane(back)
    robot = standing.copy()
    robot[..., 1] = -robot[..., 1]  # upright: the view turned upside down
    frames = np.linspace(0.15, 0.85, 3) * poses.num_frames
    fig, axes = plt.subplots(3, 3, figsize=(10.5, 9.0))
    bones = (("shoulder", "elbow", "upper arm", "tab:red"), ("elbow", "wrist", "forearm", "tab:blue"))
    torso = (
        ("neck", "r_shoulder"),
        ("neck", "l_shoulder"),
        ("neck", "r_hip"),
        ("neck", "l_hip"),
        ("neck", "nose"),
    )
    for col, f in enumerate(frames.astype(int)):
        ax = axes[0, col]
        for p, c in (
            torso
            + tuple((f"{s}_shoulder", f"{s}_elbow") for s in "rl")
            + tuple((f"{s}_elbow", f"{s}_wrist") for s in "rl")
        ):
            pa, pb = dancer[f, index_of(p)], dancer[f, index_of(c)]
            ax.plot([pa[0], pb[0]], [pa[1], pb[1]], color="0.7", lw=2)
        for p, c, label, color in bones:
            pa, pb = dancer[f, index_of(f"r_{p}")], dancer[f, index_of(f"r_{c}")]
            ax.plot([pa[0], pb[0]], [pa[1], pb[1]], color=color, lw=5, label=label)
        ax.set_title(
            f"dancer, t = {f / poses.fps:.1f} s" + (" (mirrored)" if chor.source["mirrored"] else "")
        )
        ax.set_aspect("equal")
        ax.axis("off")
        for row, pts, title in ((1, standing, "WX250S arm as it stands (front view)"),
                                (2, robot, "... and upside down, as the metric compares it")):  # fmt: skip
            ax = axes[row, col]
            for p, c, label, color in bones:
                pa, pb = pts[f, index_of(f"r_{p}")], pts[f, index_of(f"r_{c}")]
                ax.plot([pa[0], pb[0]], [pa[1], pb[1]], color=color, lw=5, marker="o", label=label)
            s0 = pts[f, index_of("r_shoulder")]
            reach = float(
                np.linalg.norm(pts[:, index_of("r_elbow")] - pts[:, index_of("r_shoulder")], axis=1).max()
            )
            reach += float(
                np.linalg.norm(pts[:, index_of("r_wrist")] - pts[:, index_of("r_elbow")], axis=1).max()
            )
            ax.plot([s0[0] - 0.3 * reach, s0[0] + 0.3 * reach], [s0[1], s0[1]], color="k", lw=1, ls=":")
            if row == 1:
                q = chor.positions[f]
                text = "\n".join(
                    f"{n} {np.degrees(v):+.0f}°" for n, v in zip(cfg.joint_names[:4], q[:4], strict=True)
                )
                ax.text(0.02, 0.02, text, transform=ax.transAxes, fontsize=7, family="monospace", va="bottom")
            ax.set_title(title, fontsize=9)
            ax.set_aspect("equal")
            ax.set_xlim(s0[0] - 1.05 * reach, s0[0] + 1.05 * reach)
            ax.set_ylim(s0[1] - 1.05 * reach, s0[1] + 1.05 * reach)
            ax.axis("off")
    axes[0, 0].legend(loc="upper left", fontsize=8, frameon=False)
    fig.suptitle(
        f"Arm mode: the arm follows the dancer's {chor.source['followed_arm'].replace('_', ' ')} "
        '(follow = "auto", arm_mount = "upright")\n'
        "base yaw + shoulder ← upper-arm direction;  elbow (+ forearm roll) ← forearm direction;  "
        "wrist angle/rotate and gripper held at home",
        fontsize=9,
    )
    fig.tight_layout()
    a.output.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(a.output, dpi=90)
    print(f"wrote {a.output}")
    del side


if __name__ == "__main__":
    main()

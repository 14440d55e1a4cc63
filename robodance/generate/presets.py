"""The model presets (``paper``, ``default``, ``transformer``, ``dnn``, ``ae``) as plain, torch-free values.

A preset fixes the architecture, the data representation and the training recipe. It is stored,
field by field, in every checkpoint and in every exported ONNX model (``model_args``), so that a
model is rebuilt from its file alone (the nanoGPT ``GPTConfig`` idea).

Kinds (how a model sees the dance) are a registry, :data:`KINDS`: one :class:`ModelKind` per kind
says what the data, runtime and training code need to know about it, and the modules that differ
by kind look their part up by the kind's name (``model.BUILDERS``, ``train.BATCHERS``,
``runtime.Generator._ROLLOUTS``; CONTRIBUTING.md says how to add one):

* ``joint_lstm`` (paper): the stream of joint steps ``(x, y, c)``, 18 per frame, min-max scaled to
  [0, 1] per channel. A window of ``lookback`` steps predicts the next step with an MDN. This is the
  seed paper's Keras model (LSTM 128 -> LSTM 128 -> MDN(3, 10)).
* ``frame_lstm`` (default): one step per frame of the upper-body joints; input = standardised
  positions, standardised velocities and (optionally) the beat phase; the MDN predicts the next
  velocity, which is integrated.
* ``frame_tf`` (transformer): the frame LSTM's inputs and anchored MDN, with a causal transformer
  in place of the LSTM (pre-LN blocks, heads of 32, each frame attending to the ``lookback``
  frames before it with ALiBi distance penalties instead of positions); trained on chunks like
  the LSTM, run with a rolling key/value cache.
* ``window_mlp`` (dnn): an MLP on the last ``lookback`` frames predicts the next frame.
* ``frame_ae`` (ae): a dense autoencoder of single frames; generation walks its latent space.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Final, Literal

from robodance.errors import ModelError, UsageError

__all__ = ["KINDS", "PRESETS", "Kind", "ModelKind", "Preset", "get_preset", "kind_of", "preset_from_dict"]

Kind = Literal["joint_lstm", "frame_lstm", "frame_tf", "window_mlp", "frame_ae"]

#: Keypoints per frame of the joint-step stream (COCO-18; robodance.pose.skeleton.NUM_KEYPOINTS).
_JOINTS_PER_FRAME: Final[int] = 18


@dataclass(frozen=True)
class ModelKind:
    """What the rest of the generator needs to know about one kind of model.

    Attributes:
        name: The kind's name, as presets, checkpoints and ONNX metadata store it.
        summary: One line: how the model sees the dance.
        joint_steps: The model steps through joints, 18 steps ``(x, y, c)`` per frame of all
            COCO-18 keypoints (the paper's representation); otherwise it sees frames of the
            modelled upper-body joints, ``(x, y)`` each.
        windowed: Each prediction sees the last ``lookback`` steps (a prime must fill them).
        recurrent: A stateful model over frames (an LSTM, or a transformer with its key/value
            cache), trained on chunks of ``chunk`` frames and run with its state carried along;
            its inputs are standardised positions and velocities (and the beat phase when
            conditioned), and it predicts the next velocity (and the position when anchored). The
            other frame kinds are min-max scaled, as in the paper.
        single_thread: Train on one CPU thread unless told otherwise (a small-batch model,
            where more threads only add synchronisation).
    """

    name: Kind
    summary: str
    joint_steps: bool = False
    windowed: bool = False
    recurrent: bool = False
    single_thread: bool = False

    @property
    def frame_window(self) -> bool:
        """A window of ``lookback`` frames (not joint steps): a prime must be that long."""
        return self.windowed and not self.joint_steps

    def min_frames(self, preset: Preset) -> int:
        """The fewest frames (at the preset's fps) a sequence needs to give one training example."""
        if self.joint_steps:
            return math.ceil((preset.lookback + 1) / _JOINTS_PER_FRAME)
        if self.windowed:
            return preset.lookback + 1
        if self.recurrent:
            return preset.chunk + 1
        return 1


KINDS: Final[dict[str, ModelKind]] = {
    k.name: k
    for k in (
        ModelKind("joint_lstm", "LSTM-MDN over the stream of joint steps (the paper's model)",
                  joint_steps=True, windowed=True, single_thread=True),
        ModelKind("frame_lstm", "LSTM-MDN over frames: positions and velocities in, next velocity out",
                  recurrent=True),
        ModelKind("frame_tf", "causal transformer-MDN over frames (sliding-window ALiBi attention, key/value cache)",
                  recurrent=True),
        ModelKind("window_mlp", "MLP from the last lookback frames to the next frame", windowed=True),
        ModelKind("frame_ae", "dense autoencoder of single frames; generation walks its latent space"),
    )
}  # fmt: skip


def kind_of(name: str) -> ModelKind:
    """The registered kind called ``name``; :class:`ModelError` listing the known kinds otherwise."""
    try:
        return KINDS[name]
    except KeyError:
        raise ModelError(f"unknown model kind {name!r}; known: {', '.join(KINDS)}") from None


@dataclass(frozen=True)
class Preset:
    """Architecture, representation and training recipe of one model family.

    Attributes:
        name: Preset name (``paper``, ``default``, ``transformer``, ``dnn``, ``ae``).
        kind: How the model sees the dance (module doc).
        fps: Frame rate the model works at, Hz; training data is resampled to it.
        hidden: LSTM units per layer, the transformer's width (heads of 32), or the widths of the
            MLP / encoder layers.
        layers: Number of LSTM layers or transformer blocks.
        mixtures: MDN mixture components; 1 for the regression baselines.
        latent: Autoencoder latent size (``frame_ae`` only).
        lookback: Window length in steps (``joint_lstm``: joint steps; ``window_mlp``: frames;
            ``frame_tf``: the frames before it each frame attends to, per block).
        chunk: Training sequence length in frames of the stateful kinds (``frame_lstm``: truncated
            BPTT; ``frame_tf``: the chunk its sliding-window attention runs over in training).
        condition: ``"auto"`` (use the beat phase when every training sequence has a ``beat``
            label) or ``"none"``.
        epochs: Default number of epochs.
        batch_size: Global batch (split across ranks under DDP).
        lr: Adam learning rate.
        lr_final: Learning rate at the last epoch as a fraction of ``lr`` (cosine decay).
        clip: Gradient-norm clip (the paper clipped against NaN losses).
        anchor: ``frame_lstm``: when > 0 the MDN predicts the next frame's velocity *and* position,
            and generation blends the integrated velocity with the predicted position by this
            factor per frame (a complementary filter; see ``docs/generate.md``).
    """

    name: str
    kind: Kind
    fps: float = 30.0
    hidden: tuple[int, ...] = (128,)
    layers: int = 2
    mixtures: int = 10
    latent: int = 0
    lookback: int = 0
    chunk: int = 0
    condition: Literal["auto", "none"] = "none"
    anchor: float = 0.0
    epochs: int = 20
    batch_size: int = 2
    lr: float = 1e-3
    lr_final: float = 1.0
    clip: float = 1.0

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable fields (tuples become lists)."""
        d = dataclasses.asdict(self)
        d["hidden"] = list(self.hidden)
        return d

    def replace(self, **changes: Any) -> Preset:
        """A copy with some fields changed."""
        return dataclasses.replace(self, **changes)

    @property
    def spec(self) -> ModelKind:
        """The registry entry of :attr:`kind`."""
        return kind_of(self.kind)


PRESETS: Final[dict[str, Preset]] = {
    # The paper's Keras model (Fig 4.1): LSTM(128, return_sequences) -> LSTM(128) -> MDN(D=3, N=10);
    # trained 20 epochs at batch 2 with gradient clipping (its "Training" section). Adam at the Keras
    # default learning rate 1e-3; the paper does not name the optimiser's settings.
    "paper": Preset(
        name="paper",
        kind="joint_lstm",
        hidden=(128,),
        layers=2,
        mixtures=10,
        lookback=18,
        epochs=20,
        batch_size=2,
        lr=1e-3,
        clip=1.0,
    ),
    # robodance's generator: frame-level LSTM-MDN on upper-body positions and velocities, optional
    # beat-phase input; the MDN predicts velocity and position, and generation anchors the integrated
    # velocity to the predicted position (5 % a frame: drift decays with a time constant of 20 frames,
    # 0.67 s), which keeps minute-long roll-outs bounded and moving. Sizes chosen for speed (5,000+
    # frames/s in onnxruntime on one thread) and a < 5 MB ONNX file; 120 epochs of 4 s chunks.
    "default": Preset(
        name="default",
        kind="frame_lstm",
        hidden=(256,),
        layers=2,
        mixtures=8,
        chunk=120,
        condition="auto",
        anchor=0.05,
        epochs=120,
        batch_size=16,
        lr=2e-3,
        lr_final=0.05,
        clip=1.0,
    ),
    # The paper's "DNN" table is NVIDIA's PilotNet (a steering-angle net); we implement what its text
    # describes instead: an MLP from a lookback of 25 frames to the next frame.
    "dnn": Preset(
        name="dnn",
        kind="window_mlp",
        hidden=(512, 256),
        mixtures=1,
        lookback=25,
        epochs=30,
        batch_size=64,
        lr=1e-3,
        clip=1.0,
    ),
    # The paper's autoencoder: dense + LeakyReLU encoder, mirrored decoder, MSE on single frames.
    "ae": Preset(
        name="ae",
        kind="frame_ae",
        hidden=(128, 64),
        mixtures=1,
        latent=8,
        epochs=30,
        batch_size=64,
        lr=1e-3,
        clip=1.0,
    ),
}

# A causal transformer-MDN over frames (issue 19): the default preset's representation, beat
# conditioning, anchored MDN, chunks and optimiser, with 3 pre-LN blocks of width 128 (4 heads),
# each frame attending to the 2 s before it (ALiBi), instead of the LSTM. The step graph carries a
# key/value cache of 60 frames. 80 epochs (the LSTM's 120 cost more than the two CPU cores it is
# trained on here can give a transformer of 3 seeds).
PRESETS["transformer"] = PRESETS["default"].replace(
    name="transformer", kind="frame_tf", hidden=(128,), layers=3, lookback=60, epochs=80
)


def get_preset(name: str) -> Preset:
    """The preset called ``name``; :class:`UsageError` listing the valid names otherwise."""
    try:
        return PRESETS[name]
    except KeyError:
        raise UsageError(f"unknown preset {name!r}; valid: {', '.join(PRESETS)}") from None


def preset_from_dict(d: dict[str, Any]) -> Preset:
    """Rebuild a :class:`Preset` from :meth:`Preset.to_dict` output (checkpoint or ONNX metadata)."""
    fields = {f.name for f in dataclasses.fields(Preset)}
    unknown = set(d) - fields
    if unknown:
        raise ModelError(f"model arguments have unknown fields {sorted(unknown)}")
    try:
        kw = dict(d)
        kw["hidden"] = tuple(int(h) for h in kw.get("hidden", (128,)))
        preset = Preset(**kw)
    except TypeError as e:
        raise ModelError(f"invalid model arguments: {e}") from e
    kind_of(preset.kind)  # a kind this robodance does not know: say so here, not deep in a module
    return preset

"""The generator networks in torch: the paper's LSTM-MDN, robodance's frame LSTM-MDN, two baselines.

Every model has two faces:

* ``loss(batch)``: the training objective on a batch of windows (mean over examples and steps).
* ``step_module()``: one generation step ``(x, state) -> (mdn_params, new_state)`` as a small,
  loop-free ``nn.Module`` that :mod:`robodance.generate.export` turns into ONNX. For the window
  models (``paper``, ``dnn``) the "state" is the rolling window of the last inputs; for the frame
  LSTM it is the ``(h, c)`` of every layer; the autoencoder's second input is latent noise.

MDN outputs use keras-mdn-layer's layout and activations (see :mod:`robodance.generate.mdn`); the
torch loss here equals :func:`robodance.generate.mdn.nll` (tested).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, Final

import torch
from torch import Tensor, nn

from robodance.generate.mdn import SIGMA_EPS
from robodance.generate.presets import Preset

__all__ = [
    "BUILDERS",
    "FrameAE",
    "FrameLSTM",
    "FrameTransformer",
    "GeneratorModel",
    "JointLSTM",
    "MDNHead",
    "WindowMLP",
    "build_model",
    "count_parameters",
    "mdn_nll",
]


def mdn_nll(params: Tensor, target: Tensor, dim: int, mixtures: int) -> Tensor:
    """Mean negative log-likelihood of ``target (..., D)`` under MDN ``params (..., N(2D+1))``, nats."""
    nd = mixtures * dim
    lead = params.shape[:-1]
    mu = params[..., :nd].reshape(*lead, mixtures, dim)
    sigma = params[..., nd : 2 * nd].reshape(*lead, mixtures, dim)
    logits = params[..., 2 * nd :]
    z = (target.unsqueeze(-2) - mu) / sigma
    comp = -0.5 * (z * z).sum(-1) - torch.log(sigma).sum(-1) - 0.5 * dim * math.log(2 * math.pi)
    ll = torch.logsumexp(torch.log_softmax(logits, dim=-1) + comp, dim=-1)
    return -ll.mean()


class MDNHead(nn.Module):
    """keras-mdn-layer's ``MDN(D, N)``: three dense heads, mu (linear), sigma (ELU + 1 + eps), pi logits."""

    def __init__(self, in_features: int, dim: int, mixtures: int) -> None:
        super().__init__()
        self.dim, self.mixtures = dim, mixtures
        self.mu = nn.Linear(in_features, mixtures * dim)
        self.sigma = nn.Linear(in_features, mixtures * dim)
        self.pi = nn.Linear(in_features, mixtures)

    def forward(self, h: Tensor) -> Tensor:
        """``(..., in)`` -> ``(..., N(2D+1))`` ``[mu | sigma | logits]``."""
        sigma = nn.functional.elu(self.sigma(h)) + 1.0 + SIGMA_EPS
        return torch.cat([self.mu(h), sigma, self.pi(h)], dim=-1)


def _keras_init_lstm(lstm: nn.LSTM) -> None:
    """Keras' LSTM initialisation: Glorot-uniform input weights, orthogonal recurrent weights, zero
    biases except the forget gate at 1 (``unit_forget_bias``). torch's two bias vectors act as one."""
    h = lstm.hidden_size
    for name, p in lstm.named_parameters():
        if name.startswith("weight_ih"):
            for k in range(4):
                nn.init.xavier_uniform_(p.data[k * h : (k + 1) * h])
        elif name.startswith("weight_hh"):
            for k in range(4):
                nn.init.orthogonal_(p.data[k * h : (k + 1) * h])
        elif name.startswith("bias"):
            p.data.zero_()
            if name.startswith("bias_ih"):
                p.data[h : 2 * h] = 1.0  # torch gate order i, f, g, o


def _lstm_cell(
    x: Tensor, h: Tensor, c: Tensor, w_ih: Tensor, w_hh: Tensor, b: Tensor
) -> tuple[Tensor, Tensor]:
    """One LSTM step with torch's gate order (i, f, g, o); shapes ``(B, in)``, ``(B, H)``."""
    gates = x @ w_ih.t() + h @ w_hh.t() + b
    i, f, g, o = gates.chunk(4, dim=-1)
    c = torch.sigmoid(f) * c + torch.sigmoid(i) * torch.tanh(g)
    return torch.sigmoid(o) * torch.tanh(c), c


def _lstm_weights(lstm: nn.LSTM, layer: int) -> tuple[Tensor, Tensor, Tensor]:
    w_ih = getattr(lstm, f"weight_ih_l{layer}")
    w_hh = getattr(lstm, f"weight_hh_l{layer}")
    b = getattr(lstm, f"bias_ih_l{layer}") + getattr(lstm, f"bias_hh_l{layer}")
    return w_ih, w_hh, b


class GeneratorModel(nn.Module):
    """Common interface of the models."""

    dim: int
    mixtures: int

    def loss(self, batch: dict[str, Tensor]) -> Tensor:  # pragma: no cover - abstract
        raise NotImplementedError

    def step_module(self) -> nn.Module:  # pragma: no cover - abstract
        raise NotImplementedError

    def step_io(self) -> dict[str, Any]:  # pragma: no cover - abstract
        """Names and shapes of the step graph's inputs and outputs (batch 1)."""
        raise NotImplementedError


def _stateful_io(input_dim: int, dim: int, mixtures: int, state_size: int) -> dict[str, Any]:
    """The step graph of a stateful frame model: ``(x, state) -> (params, state_out)``, batch 1."""
    p = mixtures * (2 * dim + 1)
    return {
        "inputs": {"x": [1, input_dim], "state": [1, state_size]},
        "outputs": {"params": [1, p], "state_out": [1, state_size]},
        "state": {"state": "state_out"},
    }


# -- paper: LSTM over joint steps --------------------------------------------------------------


class JointLSTM(GeneratorModel):
    """The paper's model: LSTM(128, seq) -> LSTM(128) -> MDN(3, 10) over windows of 18 joint steps.

    Input ``(B, L, 3)`` scaled joint steps (x, y, c); output ``(B, 70)``: the next step's mixture.
    """

    def __init__(self, hidden: int = 128, layers: int = 2, mixtures: int = 10, lookback: int = 18) -> None:
        super().__init__()
        self.dim, self.mixtures, self.lookback = 3, mixtures, lookback
        self.lstm = nn.LSTM(3, hidden, num_layers=layers, batch_first=True)
        _keras_init_lstm(self.lstm)
        self.head = MDNHead(hidden, 3, mixtures)

    def forward(self, window: Tensor) -> Tensor:
        y, _ = self.lstm(window)
        out: Tensor = self.head(y[:, -1])
        return out

    def loss(self, batch: dict[str, Tensor]) -> Tensor:
        return mdn_nll(self(batch["x"]), batch["y"], self.dim, self.mixtures)

    def step_module(self) -> nn.Module:
        return _JointLSTMStep(self)

    def step_io(self) -> dict[str, Any]:
        return {
            "inputs": {"x": [1, 3], "window": [1, self.lookback, 3]},
            "outputs": {"params": [1, self.mixtures * 7], "window_out": [1, self.lookback, 3]},
            "state": {"window": "window_out"},
        }


class _JointLSTMStep(nn.Module):
    """Shift ``x`` into the window, run both LSTMs over it from a zero state (as trained), emit the MDN."""

    def __init__(self, m: JointLSTM) -> None:
        super().__init__()
        self.m = m

    def forward(self, x: Tensor, window: Tensor) -> tuple[Tensor, Tensor]:
        window = torch.cat([window[:, 1:], x.unsqueeze(1)], dim=1)
        seq = [window[:, t] for t in range(self.m.lookback)]
        lstm = self.m.lstm
        for layer in range(lstm.num_layers):
            w_ih, w_hh, b = _lstm_weights(lstm, layer)
            h = torch.zeros(x.shape[0], lstm.hidden_size, dtype=x.dtype)
            c = torch.zeros_like(h)
            out = []
            for xt in seq:
                h, c = _lstm_cell(xt, h, c, w_ih, w_hh, b)
                out.append(h)
            seq = out
        return self.m.head(seq[-1]), window


# -- default: frame-level LSTM ------------------------------------------------------------------


class FrameLSTM(GeneratorModel):
    """robodance's generator: a stacked LSTM over frames with an MDN on the next frame's velocity.

    Input ``(B, T, 2D + C)`` (scaled positions, scaled velocities, conditioning); output
    ``(B, T, N(2D+1))``, the mixture of the next frame's scaled velocity.
    """

    def __init__(
        self, input_dim: int, dim: int, hidden: int = 256, layers: int = 2, mixtures: int = 8
    ) -> None:
        super().__init__()
        self.input_dim, self.dim, self.mixtures = input_dim, dim, mixtures
        self.lstm = nn.LSTM(input_dim, hidden, num_layers=layers, batch_first=True)
        _keras_init_lstm(self.lstm)
        self.head = MDNHead(hidden, dim, mixtures)

    def forward(
        self, x: Tensor, state: tuple[Tensor, Tensor] | None = None
    ) -> tuple[Tensor, tuple[Tensor, Tensor]]:
        y, new_state = self.lstm(x, state)
        return self.head(y), new_state

    def loss(self, batch: dict[str, Tensor]) -> Tensor:
        params, _ = self(batch["x"])
        return mdn_nll(params, batch["y"], self.dim, self.mixtures)

    @property
    def state_size(self) -> int:
        return 2 * self.lstm.num_layers * self.lstm.hidden_size

    def step_module(self) -> nn.Module:
        return _FrameLSTMStep(self)

    def step_io(self) -> dict[str, Any]:
        return _stateful_io(self.input_dim, self.dim, self.mixtures, self.state_size)


class _FrameLSTMStep(nn.Module):
    """One frame: ``state`` packs ``[h_0, c_0, h_1, c_1, ...]`` in one ``(1, 2 L H)`` tensor (one ONNX
    input and output instead of 2 L, which saves onnxruntime call overhead)."""

    def __init__(self, m: FrameLSTM) -> None:
        super().__init__()
        self.m = m

    def forward(self, x: Tensor, state: Tensor) -> tuple[Tensor, Tensor]:
        lstm = self.m.lstm
        hsz = lstm.hidden_size
        parts = []
        inp = x
        for layer in range(lstm.num_layers):
            h = state[:, (2 * layer) * hsz : (2 * layer + 1) * hsz]
            c = state[:, (2 * layer + 1) * hsz : (2 * layer + 2) * hsz]
            h, c = _lstm_cell(inp, h, c, *_lstm_weights(lstm, layer))
            parts += [h, c]
            inp = h
        return self.m.head(inp), torch.cat(parts, dim=-1)


# -- transformer: a causal transformer over frames ------------------------------------------------


def _alibi_slopes(heads: int) -> Tensor:
    """ALiBi's per-head slopes ``2^(-8 (h + 1) / H)`` (Press et al. 2022): head ``h`` scores a key
    ``d`` frames back ``slope_h * d`` lower, so the heads range from a long to a short memory."""
    return torch.tensor([2.0 ** (-8.0 * (h + 1) / heads) for h in range(heads)])


#: The score of a masked key (finite, so that the exported graph never computes ``-inf - -inf``).
_MASKED: Final[float] = -1e4


class _Block(nn.Module):
    """Pre-LN transformer block: ALiBi causal self-attention, then a GELU MLP (4x), both residual."""

    def __init__(self, d: int, heads: int) -> None:
        super().__init__()
        self.heads, self.dh = heads, d // heads
        self.ln1, self.ln2 = nn.LayerNorm(d), nn.LayerNorm(d)
        self.qkv = nn.Linear(d, 3 * d)
        self.proj = nn.Linear(d, d)
        self.mlp = nn.Sequential(nn.Linear(d, 4 * d), nn.GELU(), nn.Linear(4 * d, d))

    def split(self, a: Tensor) -> tuple[Tensor, Tensor, Tensor]:
        """``(..., T, d)`` -> q, k, v of shape ``(..., H, T, dh)``."""
        *lead, t, _ = a.shape
        qkv = self.qkv(a).reshape(*lead, t, 3, self.heads, self.dh)
        q, k, v = qkv.unbind(-3)
        return q.transpose(-3, -2), k.transpose(-3, -2), v.transpose(-3, -2)

    def attend(self, q: Tensor, k: Tensor, v: Tensor, bias: Tensor) -> Tensor:
        """Attention of ``q (..., H, Tq, dh)`` over ``k, v (..., H, Tk, dh)`` with additive ``bias``;
        the result merged back to ``(..., Tq, d)``."""
        scores = (q @ k.transpose(-2, -1)) / math.sqrt(self.dh) + bias
        out = torch.softmax(scores, dim=-1) @ v
        return out.transpose(-3, -2).flatten(-2)

    def finish(self, h: Tensor, att: Tensor) -> Tensor:
        h = h + self.proj(att)
        out: Tensor = h + self.mlp(self.ln2(h))
        return out


class FrameTransformer(GeneratorModel):
    """A causal transformer over frames with the frame LSTM's inputs and anchored MDN head.

    Input ``(B, T, 2D + C)`` (scaled positions, scaled velocities, conditioning), any ``T``; output
    ``(B, T, N(2D'+1))``, as :class:`FrameLSTM`. Every block attends from each frame to itself and
    the ``span`` frames before it (sliding-window attention, as Mistral's); positions enter only as
    ALiBi's distance penalties, so the step graph keeps a rolling cache of the last ``span``
    frames' keys and values and computes exactly what this sequence forward computes, however long
    the dance (tested). Deeper blocks see further back: ``layers * span`` frames in all.
    """

    def __init__(
        self, input_dim: int, dim: int, d_model: int = 128, layers: int = 3, mixtures: int = 8, span: int = 60
    ) -> None:
        super().__init__()
        if d_model % 32 or span < 1:
            raise ValueError(
                f"transformer width must be a multiple of 32 and span >= 1, got {d_model}, {span}"
            )
        self.input_dim, self.dim, self.mixtures, self.span = input_dim, dim, mixtures, span
        self.d_model, self.heads = d_model, d_model // 32
        self.inp = nn.Linear(input_dim, d_model)
        self.blocks = nn.ModuleList(_Block(d_model, self.heads) for _ in range(layers))
        self.ln_f = nn.LayerNorm(d_model)
        self.head = MDNHead(d_model, dim, mixtures)
        self.register_buffer("slopes", _alibi_slopes(self.heads), persistent=False)

    def _bias(self, t: int) -> Tensor:
        """``(H, T, T)`` ALiBi penalties, the causal mask and the span."""
        i = torch.arange(t)
        dist = (i[:, None] - i[None, :]).to(torch.float32)
        slopes: Tensor = self.slopes  # type: ignore[assignment]
        bias = -slopes[:, None, None] * dist
        return torch.where((dist < 0) | (dist > self.span), torch.full_like(bias, _MASKED), bias)

    def forward(self, x: Tensor) -> Tensor:
        bias = self._bias(x.shape[-2])
        h = self.inp(x)
        for blk in self.blocks:
            assert isinstance(blk, _Block)
            q, k, v = blk.split(blk.ln1(h))
            h = blk.finish(h, blk.attend(q, k, v, bias))
        out: Tensor = self.head(self.ln_f(h))
        return out

    def loss(self, batch: dict[str, Tensor]) -> Tensor:
        return mdn_nll(self(batch["x"]), batch["y"], self.dim, self.mixtures)

    @property
    def cache(self) -> int:
        """Frames of keys and values the step graph keeps: the span."""
        return self.span

    @property
    def state_size(self) -> int:
        """The cache's validity flags, then per block the keys and values of every cached frame."""
        return self.cache * (1 + 2 * len(self.blocks) * self.d_model)

    def step_module(self) -> nn.Module:
        return _FrameTransformerStep(self)

    def step_io(self) -> dict[str, Any]:
        return _stateful_io(self.input_dim, self.dim, self.mixtures, self.state_size)


class _FrameTransformerStep(nn.Module):
    """One frame with a rolling key/value cache packed in one ``(1, S)`` state (as the LSTM's).

    ``state = [valid (W) | block 0: k (H, W, dh), v (H, W, dh) | block 1 ...]``, ``W = span``,
    oldest frame first. A zero state is an empty cache: its frames are masked until filled, so the
    step from zeros is the first frame of a sequence.
    """

    def __init__(self, m: FrameTransformer) -> None:
        super().__init__()
        self.m = m
        w = m.cache
        slopes: Tensor = m.slopes  # type: ignore[assignment]
        dist = torch.arange(w, -1, -1, dtype=torch.float32)  # cached frames w..1 back, then the new one
        self.register_buffer("alibi", (-slopes[:, None] * dist)[:, None, :], persistent=False)  # (H, 1, W+1)

    def forward(self, x: Tensor, state: Tensor) -> tuple[Tensor, Tensor]:
        m = self.m
        w, hds, dh = m.cache, m.heads, m.d_model // m.heads
        valid = torch.cat([state[:, :w], torch.ones_like(state[:, :1])], dim=-1)  # (1, W+1)
        alibi: Tensor = self.alibi  # type: ignore[assignment]
        bias = alibi + ((1.0 - valid) * _MASKED)[:, None, None, :]  # (1, H, 1, W+1)
        h = m.inp(x)[:, None, :]  # (1, 1, d)
        parts = [valid[:, 1:]]
        off = w
        size = hds * w * dh
        for blk in m.blocks:
            assert isinstance(blk, _Block)
            k_old = state[:, off : off + size].reshape(1, hds, w, dh)
            v_old = state[:, off + size : off + 2 * size].reshape(1, hds, w, dh)
            off += 2 * size
            q, k, v = blk.split(blk.ln1(h))  # (1, H, 1, dh)
            k_all, v_all = torch.cat([k_old, k], dim=2), torch.cat([v_old, v], dim=2)
            h = blk.finish(h, blk.attend(q, k_all, v_all, bias))
            parts += [k_all[:, :, 1:].reshape(1, size), v_all[:, :, 1:].reshape(1, size)]
        return m.head(m.ln_f(h[:, 0])), torch.cat(parts, dim=-1)


# -- dnn: MLP on a window of frames ---------------------------------------------------------------


class WindowMLP(GeneratorModel):
    """Baseline: an MLP from the last ``lookback`` scaled frames ``(B, L, D)`` to the next frame.

    The output is a one-component Gaussian (``N = 1``; its sigma is predicted too), so that the
    regression baseline samples through the same MDN code; its mean is the MSE-style prediction.
    """

    def __init__(self, dim: int, lookback: int = 25, hidden: tuple[int, ...] = (512, 256)) -> None:
        super().__init__()
        self.dim, self.mixtures, self.lookback = dim, 1, lookback
        layers: list[nn.Module] = []
        width = dim * lookback
        for h in hidden:
            layers += [nn.Linear(width, h), nn.ReLU()]
            width = h
        self.body = nn.Sequential(*layers)
        self.head = MDNHead(width, dim, 1)

    def forward(self, window: Tensor) -> Tensor:
        out: Tensor = self.head(self.body(window.flatten(1)))
        return out

    def loss(self, batch: dict[str, Tensor]) -> Tensor:
        return mdn_nll(self(batch["x"]), batch["y"], self.dim, 1)

    def step_module(self) -> nn.Module:
        return _WindowStep(self)

    def step_io(self) -> dict[str, Any]:
        return {
            "inputs": {"x": [1, self.dim], "window": [1, self.lookback, self.dim]},
            "outputs": {"params": [1, 2 * self.dim + 1], "window_out": [1, self.lookback, self.dim]},
            "state": {"window": "window_out"},
        }


class _WindowStep(nn.Module):
    def __init__(self, m: WindowMLP) -> None:
        super().__init__()
        self.m = m

    def forward(self, x: Tensor, window: Tensor) -> tuple[Tensor, Tensor]:
        window = torch.cat([window[:, 1:], x.unsqueeze(1)], dim=1)
        return self.m(window), window


# -- ae: frame autoencoder -------------------------------------------------------------------------


class FrameAE(GeneratorModel):
    """Baseline: the paper's dense autoencoder (LeakyReLU encoder, mirrored decoder) of single frames.

    Trained on reconstruction MSE like the paper. Generation is a walk in latent space: the next frame
    is ``decode(encode(x) + s * noise)``, with ``s`` the per-dimension standard deviation of
    frame-to-frame latent steps in the training data (``latent_step``, set after training) and
    ``noise`` standard normal from the caller (times the temperature). The output is a one-component
    Gaussian whose sigma is the training reconstruction error (``recon_sigma``).
    """

    def __init__(self, dim: int, hidden: tuple[int, ...] = (128, 64), latent: int = 8) -> None:
        super().__init__()
        self.dim, self.mixtures, self.latent = dim, 1, latent
        enc: list[nn.Module] = []
        width = dim
        for h in hidden:
            enc += [nn.Linear(width, h), nn.LeakyReLU(0.2)]
            width = h
        enc.append(nn.Linear(width, latent))
        dec: list[nn.Module] = []
        width = latent
        for h in reversed(hidden):
            dec += [nn.Linear(width, h), nn.LeakyReLU(0.2)]
            width = h
        dec.append(nn.Linear(width, dim))
        self.encoder, self.decoder = nn.Sequential(*enc), nn.Sequential(*dec)
        self.register_buffer("latent_step", torch.ones(latent))
        self.register_buffer("recon_sigma", torch.full((dim,), 0.01))

    def forward(self, x: Tensor) -> Tensor:
        out: Tensor = self.decoder(self.encoder(x))
        return out

    def loss(self, batch: dict[str, Tensor]) -> Tensor:
        return nn.functional.mse_loss(self(batch["x"]), batch["x"])

    @torch.no_grad()
    def calibrate(self, frames: list[Tensor]) -> None:
        """Set ``latent_step`` and ``recon_sigma`` from the training sequences ``(T, D)``."""
        steps, errs = [], []
        for f in frames:
            z = self.encoder(f)
            if len(f) > 1:
                steps.append(z[1:] - z[:-1])
            errs.append(self(f) - f)
        latent_step: Tensor = self.latent_step  # type: ignore[assignment]
        recon_sigma: Tensor = self.recon_sigma  # type: ignore[assignment]
        if steps:
            latent_step.copy_(torch.cat(steps).std(dim=0).clamp_min(1e-4))
        recon_sigma.copy_(torch.cat(errs).std(dim=0).clamp_min(1e-4))

    def step_module(self) -> nn.Module:
        return _AEStep(self)

    def step_io(self) -> dict[str, Any]:
        return {
            "inputs": {"x": [1, self.dim], "noise": [1, self.latent]},
            "outputs": {"params": [1, 2 * self.dim + 1]},
            "state": {},
        }


class _AEStep(nn.Module):
    def __init__(self, m: FrameAE) -> None:
        super().__init__()
        self.m = m

    def forward(self, x: Tensor, noise: Tensor) -> Tensor:
        latent_step: Tensor = self.m.latent_step  # type: ignore[assignment]
        recon_sigma: Tensor = self.m.recon_sigma  # type: ignore[assignment]
        mu = self.m.decoder(self.m.encoder(x) + noise * latent_step)
        sigma = recon_sigma.expand_as(mu)
        return torch.cat([mu, sigma, torch.zeros_like(mu[:, :1])], dim=-1)


# -- construction ------------------------------------------------------------------------------------


#: Kind name -> the network of a preset of that kind, given the MDN dimension and the features per step.
BUILDERS: Final[dict[str, Callable[[Preset, int, int], GeneratorModel]]] = {
    "joint_lstm": lambda p, dim, input_dim: JointLSTM(p.hidden[0], p.layers, p.mixtures, p.lookback),
    "frame_lstm": lambda p, dim, input_dim: FrameLSTM(input_dim, dim, p.hidden[0], p.layers, p.mixtures),
    "frame_tf": lambda p, dim, input_dim: FrameTransformer(
        input_dim, dim, p.hidden[0], p.layers, p.mixtures, p.lookback
    ),
    "window_mlp": lambda p, dim, input_dim: WindowMLP(dim, p.lookback, p.hidden),
    "frame_ae": lambda p, dim, input_dim: FrameAE(dim, p.hidden, p.latent),
}


def build_model(preset: Preset, dim: int, input_dim: int) -> GeneratorModel:
    """The network for ``preset`` with MDN dimension ``dim`` and ``input_dim`` features per step."""
    return BUILDERS[preset.spec.name](preset, dim, input_dim)


def count_parameters(model: nn.Module) -> dict[str, int]:
    """Trainable parameters two ways.

    ``torch``: every tensor. ``keras``: as Keras counts the same network, with one bias vector per
    LSTM gate: torch's ``bias_hh`` duplicates ``bias_ih`` (they are only ever summed), so it is left
    out. For the paper preset ``keras`` is the paper's 208,198 and ``torch`` is 1,024 more.
    """
    total = sum(p.numel() for p in model.parameters() if p.requires_grad)
    dup = sum(p.numel() for n, p in model.named_parameters() if n.split(".")[-1].startswith("bias_hh_l"))
    return {"torch": total, "keras": total - dup}

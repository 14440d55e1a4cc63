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
    """Common interface of the four models."""

    dim: int
    mixtures: int

    def loss(self, batch: dict[str, Tensor]) -> Tensor:  # pragma: no cover - abstract
        raise NotImplementedError

    def step_module(self) -> nn.Module:  # pragma: no cover - abstract
        raise NotImplementedError

    def step_io(self) -> dict[str, Any]:  # pragma: no cover - abstract
        """Names and shapes of the step graph's inputs and outputs (batch 1)."""
        raise NotImplementedError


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
        p = self.mixtures * (2 * self.dim + 1)
        return {
            "inputs": {"x": [1, self.input_dim], "state": [1, self.state_size]},
            "outputs": {"params": [1, p], "state_out": [1, self.state_size]},
            "state": {"state": "state_out"},
        }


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

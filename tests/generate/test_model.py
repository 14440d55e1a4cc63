"""The torch models: the paper's parameter count, torch loss == numpy loss, step graphs == sequence models."""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from robodance.generate import mdn  # noqa: E402
from robodance.generate.model import (  # noqa: E402
    FrameAE,
    FrameLSTM,
    FrameTransformer,
    JointLSTM,
    WindowMLP,
    build_model,
    count_parameters,
    mdn_nll,
)
from robodance.generate.presets import PRESETS, get_preset  # noqa: E402


def test_paper_model_has_the_papers_208198_parameters():
    m = build_model(get_preset("paper"), 3, 3)
    counts = count_parameters(m)
    # Fig 4.1: LSTM 67,584 + LSTM 131,584 + MDN 9,030 (Keras: one bias vector per gate).
    assert counts["keras"] == 208_198
    # torch keeps bias_ih and bias_hh: 4 * 128 more per layer.
    assert counts["torch"] == 208_198 + 2 * 4 * 128
    lstm = sum(p.numel() for n, p in m.named_parameters() if n.startswith("lstm") and "bias_hh" not in n)
    assert lstm == 67_584 + 131_584
    assert sum(p.numel() for p in m.head.parameters()) == 9_030


def test_torch_loss_equals_numpy_loss():
    gen = torch.Generator().manual_seed(0)
    d, n = 4, 3
    from robodance.generate.model import MDNHead

    mh = MDNHead(8, d, n)
    h = torch.randn(50, 8, generator=gen)
    params = mh(h).detach()
    target = torch.randn(50, d, generator=gen)
    got = float(mdn_nll(params.double(), target.double(), d, n))
    want = mdn.nll(params.numpy(), target.numpy(), d, n)
    assert got == pytest.approx(want, rel=1e-12)


def test_mdn_head_sigma_is_positive():
    from robodance.generate.model import MDNHead

    mh = MDNHead(4, 2, 3)
    out = mh(torch.full((5, 4), -1e4))
    _, sigma, _ = mdn.split(out.detach().numpy(), 2, 3)
    assert (sigma > 0).all() and sigma.min() >= mdn.SIGMA_EPS * 0.99


def _close(a: torch.Tensor, b: torch.Tensor) -> None:
    np.testing.assert_allclose(a.detach().numpy(), b.detach().numpy(), atol=1e-5, rtol=1e-5)


def test_frame_lstm_step_equals_sequence():
    torch.manual_seed(0)
    m = FrameLSTM(input_dim=10, dim=4, hidden=16, layers=2, mixtures=3).eval()
    x = torch.randn(1, 7, 10)
    params_seq, _ = m(x)
    step = m.step_module()
    state = torch.zeros(1, 2 * 2 * 16)
    for t in range(7):
        p, state = step(x[:, t], state)
        _close(p, params_seq[:, t])


def test_transformer_step_with_its_cache_equals_the_sequence_forward():
    torch.manual_seed(3)
    m = FrameTransformer(input_dim=10, dim=4, d_model=64, layers=2, mixtures=3, span=5).eval()
    x = torch.randn(1, 20, 10)
    step = m.step_module()
    state = torch.zeros(1, m.state_size)
    with torch.no_grad():
        full = m(x)
        for t in range(20):  # the cache fills in 5 frames, then rolls for 15 more
            p, state = step(x[:, t], state)
            _close(p, full[:, t])
        # Causal: a frame's output does not depend on later frames ...
        later = x.clone()
        later[:, 12:] = torch.randn(1, 8, 10)
        _close(m(later)[:, :12], full[:, :12])
        # ... and the deepest block reaches layers * span frames back, not further.
        early = x.clone()
        early[:, :9] = torch.randn(1, 9, 10)
        _close(m(early)[:, 19], full[:, 19])
        assert not torch.allclose(m(early)[:, 18], full[:, 18], atol=1e-4)


def test_joint_lstm_step_equals_window_forward():
    torch.manual_seed(1)
    m = JointLSTM(hidden=16, layers=2, mixtures=10, lookback=18).eval()
    window = torch.randn(1, 18, 3)
    x = torch.randn(1, 3)
    p, new_window = m.step_module()(x, window)
    shifted = torch.cat([window[:, 1:], x[:, None]], dim=1)
    _close(new_window, shifted)
    _close(p, m(shifted))


def test_window_mlp_step_and_ae_step():
    torch.manual_seed(2)
    w = WindowMLP(dim=6, lookback=25, hidden=(16,)).eval()
    window, x = torch.randn(1, 25, 6), torch.randn(1, 6)
    p, _nw = w.step_module()(x, window)
    _close(p, w(torch.cat([window[:, 1:], x[:, None]], dim=1)))
    ae = FrameAE(dim=6, hidden=(8,), latent=3).eval()
    p_ae = ae.step_module()(x, torch.zeros(1, 3))
    _close(p_ae[:, :6], ae(x))  # zero latent noise: the plain reconstruction
    assert p_ae.shape == (1, 13)


@pytest.mark.parametrize("name", list(PRESETS))
def test_every_preset_builds_and_has_a_loss(name):
    preset = get_preset(name)
    dim = 3 if preset.kind == "joint_lstm" else 8
    in_dim = 3 if preset.kind == "joint_lstm" else (2 * dim + 4 if preset.spec.recurrent else dim)
    m = build_model(preset, dim, in_dim)
    io = m.step_io()
    assert set(io["outputs"]) >= {"params"}
    assert all(v in io["outputs"] for v in io["state"].values())

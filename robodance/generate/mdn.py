"""Mixture density network maths in numpy: split, log-likelihood, sampling (no torch here).

Parameter layout (the one of cpmpercussion/keras-mdn-layer, which the seed paper used): a vector of
``N * (2 D + 1)`` values ``[mu (N*D) | sigma (N*D) | pi logits (N)]``, component-major
(``mu[k*D + d]``). ``sigma`` is already positive: the network applies ``ELU(x) + 1 + 1e-6``
(keras-mdn-layer's ``elu_plus_one_plus_epsilon``). Each component is a Gaussian with diagonal
covariance.

Sampling follows keras-mdn-layer's ``sample_from_output`` with one documented difference:
``sigma_scale`` multiplies the *standard deviation*, whereas keras-mdn-layer's ``sigma_temp``
multiplies the variance (``sigma_temp = sigma_scale**2``).
"""

from __future__ import annotations

import math
from typing import Final

import numpy as np
import numpy.typing as npt

from robodance._types import F64
from robodance.errors import UsageError

__all__ = [
    "SIGMA_EPS",
    "check_sampling",
    "log_likelihood",
    "mixture_mean",
    "nll",
    "num_params",
    "sample",
    "sample_one",
    "split",
    "top_mean",
]

ArrayF = npt.NDArray[np.floating]

#: Added to ELU + 1 so that sigma never reaches 0 (keras-mdn-layer uses 1e-6 too; log sigma >= -13.8).
SIGMA_EPS: Final[float] = 1e-6
_LOG_2PI: Final[float] = math.log(2.0 * math.pi)


def num_params(dim: int, mixtures: int) -> int:
    """Length of an MDN parameter vector: ``N * (2 D + 1)``."""
    return mixtures * (2 * dim + 1)


def split(params: ArrayF, dim: int, mixtures: int) -> tuple[F64, F64, F64]:
    """Split ``(..., N(2D+1))`` parameters into ``mu (..., N, D)``, ``sigma (..., N, D)``, logits ``(..., N)``.

    Computation is in float64 whatever the input dtype.
    """
    p = np.asarray(params, dtype=np.float64)
    if p.shape[-1] != num_params(dim, mixtures):
        raise ValueError(f"expected {num_params(dim, mixtures)} MDN parameters, got {p.shape[-1]}")
    nd = mixtures * dim
    lead = p.shape[:-1]
    mu = p[..., :nd].reshape(*lead, mixtures, dim)
    sigma = p[..., nd : 2 * nd].reshape(*lead, mixtures, dim)
    logits = p[..., 2 * nd :]
    return mu, sigma, logits


def _log_softmax(logits: F64) -> F64:
    m = logits.max(axis=-1, keepdims=True)
    z = logits - m
    out: F64 = z - np.log(np.exp(z).sum(axis=-1, keepdims=True))
    return out


def log_likelihood(params: ArrayF, x: ArrayF, dim: int, mixtures: int) -> F64:
    """``log p(x)`` under the mixture, shape ``(...)``, natural log (nats).

    ``log sum_k pi_k prod_d N(x_d; mu_kd, sigma_kd)`` computed with log-sum-exp.

    Args:
        params: ``(..., N(2D+1))`` MDN parameters.
        x: ``(..., D)`` points.
    """
    mu, sigma, logits = split(params, dim, mixtures)
    xx = np.asarray(x, dtype=np.float64)[..., None, :]  # (..., 1, D)
    z = (xx - mu) / sigma
    comp = -0.5 * (z * z).sum(-1) - np.log(sigma).sum(-1) - 0.5 * dim * _LOG_2PI  # (..., N)
    a = _log_softmax(logits) + comp
    m = a.max(axis=-1, keepdims=True)
    out: F64 = (m + np.log(np.exp(a - m).sum(axis=-1, keepdims=True)))[..., 0]
    return out


def nll(params: ArrayF, x: ArrayF, dim: int, mixtures: int) -> float:
    """Mean negative log-likelihood (the training loss), nats per step."""
    return float(-log_likelihood(params, x, dim, mixtures).mean())


def check_sampling(temperature: float, sigma_scale: float) -> None:
    """Raise :class:`UsageError` unless ``temperature > 0`` and ``sigma_scale >= 0`` (finite)."""
    if not (math.isfinite(temperature) and temperature > 0):
        raise UsageError(f"temperature must be a number > 0, got {temperature}")
    if not (math.isfinite(sigma_scale) and sigma_scale >= 0):
        raise UsageError(f"sigma scale must be a number >= 0, got {sigma_scale}")


def sample(
    params: ArrayF,
    dim: int,
    mixtures: int,
    rng: np.random.Generator,
    *,
    temperature: float = 1.0,
    sigma_scale: float = 1.0,
) -> F64:
    """Draw one point per parameter row: ``(..., D)`` float64.

    A component is drawn from ``softmax(logits / temperature)``, then a point from that component
    with its sigma multiplied by ``sigma_scale`` (0 gives the component mean). ``temperature``
    near 0 picks the most probable component; large values make components equally likely.
    """
    check_sampling(temperature, sigma_scale)
    mu, sigma, logits = split(params, dim, mixtures)
    lead = mu.shape[:-2]
    z = logits / temperature
    z = z - z.max(axis=-1, keepdims=True)
    w = np.exp(z)
    cdf = np.cumsum(w, axis=-1)
    u = rng.random(size=(*lead, 1)) * cdf[..., -1:]
    k = np.minimum((cdf < u).sum(axis=-1), mixtures - 1)  # (...,) component index
    idx = k[..., None, None]
    m = np.take_along_axis(mu, idx, axis=-2)[..., 0, :]
    s = np.take_along_axis(sigma, idx, axis=-2)[..., 0, :]
    if sigma_scale == 0.0:
        return m
    out: F64 = m + s * sigma_scale * rng.standard_normal(size=m.shape)
    return out


def sample_one(
    params: ArrayF,
    dim: int,
    mixtures: int,
    rng: np.random.Generator,
    temperature: float = 1.0,
    sigma_scale: float = 1.0,
) -> F64:
    """:func:`sample` for one ``(N(2D+1),)`` parameter vector, without argument checks: the runtime's
    per-frame fast path. It draws the same random numbers in the same order, so both give the same
    point for the same generator state (tested)."""
    nd = mixtures * dim
    p = np.asarray(params, dtype=np.float64)
    z = p[2 * nd :] / temperature
    w = np.exp(z - z.max())
    cdf = np.cumsum(w)
    u = rng.random() * cdf[-1]
    k = min(int(np.searchsorted(cdf, u, side="left")), mixtures - 1)
    m = p[k * dim : (k + 1) * dim]
    if sigma_scale == 0.0:
        return m.copy()
    s = p[nd + k * dim : nd + (k + 1) * dim]
    out: F64 = m + s * sigma_scale * rng.standard_normal(dim)
    return out


def mixture_mean(params: ArrayF, dim: int, mixtures: int) -> F64:
    """The mixture's expectation ``sum_k pi_k mu_k``, ``(..., D)``."""
    mu, _, logits = split(params, dim, mixtures)
    w = np.exp(_log_softmax(logits))
    out: F64 = (w[..., None] * mu).sum(-2)
    return out


def top_mean(params: ArrayF, dim: int, mixtures: int) -> F64:
    """The mean of the most probable component, ``(..., D)`` (the "best guess" prediction)."""
    mu, _, logits = split(params, dim, mixtures)
    k = logits.argmax(-1)
    out: F64 = np.take_along_axis(mu, k[..., None, None], axis=-2)[..., 0, :]
    return out

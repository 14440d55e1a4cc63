"""Rotation matrices about a coordinate axis: the one home of the formula, for the BVH reader and
the corpus body model."""

from __future__ import annotations

import numpy as np

from robodance._types import F64

__all__ = ["axis_rotation"]


def axis_rotation(axis: int, angle: F64 | float) -> F64:
    """(..., 3, 3) right-handed rotations about coordinate ``axis`` (0 x, 1 y, 2 z) by ``angle`` rad.

    ``angle`` has any shape ``(...)``; the result stacks one matrix per element.
    """
    a = np.asarray(angle, dtype=np.float64)
    c, s = np.cos(a), np.sin(a)
    r = np.zeros((*a.shape, 3, 3))
    i, j = (axis + 1) % 3, (axis + 2) % 3  # cyclic, so that every axis gets the right sign
    r[..., axis, axis] = 1.0
    r[..., i, i] = c
    r[..., j, j] = c
    r[..., i, j] = -s
    r[..., j, i] = s
    return r

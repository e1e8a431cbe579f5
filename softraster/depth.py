"""Depth of a point, through the perspective matrix and back (the report's Z- and Z'-buffers).

Distances are positive: ``d = -z_eye``. With P of :func:`softraster.transforms.perspective`::

    z_clip = (n+f)/(n-f) z_eye + 2nf/(n-f),   w_clip = -z_eye = d
    z_ndc  = z_clip / w_clip = (f+n)/(f-n) - 2nf / ((f-n) d)
    depth  = (z_ndc + 1) / 2                            (glDepthRange(0, 1))
           = a + b / d,  a = f / (f-n),  b = -n f / (f-n)

so window depth is affine in 1/d. The report's linearization inverts it:
``z_e = 2nf / (f + n - z_n (f - n))`` with ``z_n = 2 depth - 1``.
"""

from __future__ import annotations

import numpy as np


def window_depth(distance, near: float, far: float):
    """Window depth in [0, 1] of points at ``distance`` (= -z_eye) from the eye.

    distance: scalar or array; returns the same shape, float64 (or float32 for float32 input).
    """
    distance = np.asarray(distance)
    dtype = np.dtype(np.float32 if distance.dtype == np.float32 else np.float64)
    d = distance.astype(dtype)
    n, f = dtype.type(near), dtype.type(far)
    z_ndc = (f + n) / (f - n) - dtype.type(2) * n * f / ((f - n) * d)
    return (z_ndc + dtype.type(1)) / dtype.type(2)


def linearize(depth, near: float, far: float):
    """The report's equation: distance z_e = 2nf / (f + n - z_n (f - n)), z_n = 2 depth - 1.

    depth: window depth, scalar or array. ``linearize(depth, n, f) / f`` is the Z'-buffer's gray.
    Returns float64 (float32 for float32 input).
    """
    depth = np.asarray(depth)
    dtype = np.dtype(np.float32 if depth.dtype == np.float32 else np.float64)
    z = depth.astype(dtype)
    n, f = dtype.type(near), dtype.type(far)
    z_n = dtype.type(2) * z - dtype.type(1)
    return dtype.type(2) * n * f / (f + n - z_n * (f - n))

"""The camera models of a rotating camera and their parameter vectors (conditioned coordinates, see
:func:`selfcal.rotating.equations.conditioner`): which intrinsics are shared across frames and which vary.

- ``"constant"`` (Hartley): one ``[fx, fy, cx, cy, skew]`` for every frame.
- ``"shared-pp-known-aspect"`` (section 4): ``[cx, cy, f_0 .. f_N]``, one principal point shared by the frames
  (estimated), ``fx_k = aspect * f_k``, ``fy_k = f_k``.
- ``"shared-pp"`` (section 5): ``[cx, cy, fx_0, fy_0, .., fx_N, fy_N]``, the shared principal point.
- ``"varying"`` (sections 3, 6): ``[fx_k, fy_k, cx_k, cy_k]`` for every frame k.
- ``"varying-known-aspect"``: ``[f_k, cx_k, cy_k]`` for every frame k, ``fx_k = aspect * f_k``: the principal
  point drifting along a zoom, square (or known-aspect) pixels. ``"varying"``'s per-frame aspect leaves each
  homography one constraint on the cameras (zero skew), which small rotations barely determine (measured: the
  focal length to 1.5-3 % at 0.5 px on a zoom panning 30 degrees and tilting 3); a known aspect adds a second.
"""

from __future__ import annotations

import numpy as np

__all__ = ["MODELS", "MIN_HOMOGRAPHIES", "parameter_names", "matrices_from_params", "params_from_matrices"]

MODELS = ("varying", "varying-known-aspect", "shared-pp", "shared-pp-known-aspect", "constant")
# Homographies each model needs: unknowns vs. the five equations a homography gives (section 3).
MIN_HOMOGRAPHIES = {
    "varying": 4,
    "varying-known-aspect": 2,
    "shared-pp": 2,
    "shared-pp-known-aspect": 1,
    "constant": 2,
}


def parameter_names(model: str, n_frames: int) -> tuple[str, ...]:
    """Names of the entries of a model's parameter vector, e.g. ``("cx", "cy", "f[0]", "f[1]")``."""
    if model == "constant":
        return ("fx", "fy", "cx", "cy", "skew")
    if model == "shared-pp-known-aspect":
        return ("cx", "cy", *(f"f[{k}]" for k in range(n_frames)))
    if model == "shared-pp":
        return ("cx", "cy", *(f"{n}[{k}]" for k in range(n_frames) for n in ("fx", "fy")))
    if model == "varying-known-aspect":
        return tuple(f"{n}[{k}]" for k in range(n_frames) for n in ("f", "cx", "cy"))
    return tuple(f"{n}[{k}]" for k in range(n_frames) for n in ("fx", "fy", "cx", "cy"))


def matrices_from_params(model: str, p: np.ndarray, n_frames: int, aspect: float = 1.0) -> np.ndarray:
    """``(n_frames, 3, 3)`` calibration matrices of a parameter vector."""
    K = np.zeros((n_frames, 3, 3))
    K[:, 2, 2] = 1.0
    if model == "constant":
        K[:] = [[p[0], p[4], p[2]], [0.0, p[1], p[3]], [0.0, 0.0, 1.0]]
    elif model == "shared-pp-known-aspect":
        K[:, 0, 0] = aspect * p[2:]
        K[:, 1, 1] = p[2:]
        K[:, 0, 2], K[:, 1, 2] = p[0], p[1]
    elif model == "shared-pp":
        K[:, 0, 0], K[:, 1, 1] = p[2::2], p[3::2]
        K[:, 0, 2], K[:, 1, 2] = p[0], p[1]
    elif model == "varying-known-aspect":
        q = p.reshape(n_frames, 3)
        K[:, 0, 0], K[:, 1, 1], K[:, 0, 2], K[:, 1, 2] = aspect * q[:, 0], q[:, 0], q[:, 1], q[:, 2]
    else:
        q = p.reshape(n_frames, 4)
        K[:, 0, 0], K[:, 1, 1], K[:, 0, 2], K[:, 1, 2] = q.T
    return K


def params_from_matrices(model: str, K: np.ndarray, aspect: float = 1.0) -> np.ndarray:
    """Inverse of :func:`matrices_from_params`; shared entries are averaged over the frames."""
    fx, fy, cx, cy, sk = K[:, 0, 0], K[:, 1, 1], K[:, 0, 2], K[:, 1, 2], K[:, 0, 1]
    if model == "constant":
        return np.array([fx.mean(), fy.mean(), cx.mean(), cy.mean(), sk.mean()])
    if model == "shared-pp-known-aspect":
        return np.concatenate([[cx.mean(), cy.mean()], 0.5 * (fx / aspect + fy)])
    if model == "shared-pp":
        return np.concatenate([[cx.mean(), cy.mean()], np.stack([fx, fy], axis=1).ravel()])
    if model == "varying-known-aspect":
        return np.stack([0.5 * (fx / aspect + fy), cx, cy], axis=1).ravel()
    return np.stack([fx, fy, cx, cy], axis=1).ravel()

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
- ``"zoom-pp-known-aspect"``: ``[cx, cy, dcx, dcy, f_0 .. f_N]``, the principal point following the zoom,
  ``(cx_k, cy_k) = (cx, cy) + (dcx, dcy) g_k`` with ``g_k = f_k / f_0 - 1`` (so ``(cx, cy)`` is frame 0's and
  ``(dcx, dcy)`` the shift per focal length ``f_0`` of zoom), ``fx_k = aspect * f_k``, ``fy_k = f_k``. A zoom
  lens's decentring follows its zoom mechanically; the per-frame principal points of
  ``"varying-known-aspect"`` rest at the long end on a rotation over a narrow field (measured: 2-3 % of the
  width per frame at zoom 4x), where this model pools the frames. It is Seo–Hong's section-4 model (fixed
  principal point, known aspect) with two more unknowns: ``N + 5`` against the ``5N`` equations of ``N``
  homographies (section 3), so 2 homographies; a fixed zoom (every ``g_k`` = 0) leaves ``dcx, dcy`` undetermined.
  ``K`` is not linear in these parameters (``dcx * f_k / f_0``): :func:`matrix_derivatives` gives ``dK/dp``.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "MODELS",
    "MIN_HOMOGRAPHIES",
    "parameter_names",
    "matrices_from_params",
    "params_from_matrices",
    "matrix_derivatives",
    "NONLINEAR_MODELS",
]

MODELS = (
    "varying",
    "varying-known-aspect",
    "zoom-pp-known-aspect",
    "shared-pp",
    "shared-pp-known-aspect",
    "constant",
)
#: Models whose ``K`` is not linear in the parameters: their ``dK/dp`` depends on ``p`` (:func:`matrix_derivatives`).
NONLINEAR_MODELS = ("zoom-pp-known-aspect",)
# Homographies each model needs: unknowns vs. the five equations a homography gives (section 3).
MIN_HOMOGRAPHIES = {
    "varying": 4,
    "varying-known-aspect": 2,
    "zoom-pp-known-aspect": 2,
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
    if model == "zoom-pp-known-aspect":
        return ("cx", "cy", "dcx", "dcy", *(f"f[{k}]" for k in range(n_frames)))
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
    elif model == "zoom-pp-known-aspect":
        f = p[4:]
        K[:, 0, 0], K[:, 1, 1] = aspect * f, f
        K[:, :2, 2] = p[:2] + np.outer(_zoom(f), p[2:4])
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


def _zoom(f: np.ndarray) -> np.ndarray:
    """``g_k = f_k / f_0 - 1`` of ``"zoom-pp-known-aspect"``: 0 at frame 0, the zoom's relative growth."""
    return f / f[0] - 1.0


def params_from_matrices(model: str, K: np.ndarray, aspect: float = 1.0) -> np.ndarray:
    """Inverse of :func:`matrices_from_params`; shared entries are averaged over the frames, and the principal
    point of ``"zoom-pp-known-aspect"`` is the least-squares line ``pp_k = c + d g_k`` through the frames'."""
    fx, fy, cx, cy, sk = K[:, 0, 0], K[:, 1, 1], K[:, 0, 2], K[:, 1, 2], K[:, 0, 1]
    if model == "zoom-pp-known-aspect":
        f = 0.5 * (fx / aspect + fy)
        A = np.column_stack([np.ones(len(f)), _zoom(f)])
        (c, d), *_ = np.linalg.lstsq(A, np.column_stack([cx, cy]), rcond=None)
        return np.concatenate([c, d, f])
    if model == "constant":
        return np.array([fx.mean(), fy.mean(), cx.mean(), cy.mean(), sk.mean()])
    if model == "shared-pp-known-aspect":
        return np.concatenate([[cx.mean(), cy.mean()], 0.5 * (fx / aspect + fy)])
    if model == "shared-pp":
        return np.concatenate([[cx.mean(), cy.mean()], np.stack([fx, fy], axis=1).ravel()])
    if model == "varying-known-aspect":
        return np.stack([0.5 * (fx / aspect + fy), cx, cy], axis=1).ravel()
    return np.stack([fx, fy, cx, cy], axis=1).ravel()


def matrix_derivatives(model: str, p: np.ndarray, n_frames: int, aspect: float = 1.0) -> np.ndarray:
    """``(n_p, n_frames, 3, 3)``: ``dK_k / dp_j`` at ``p``, exact. Every model but ``"zoom-pp-known-aspect"`` is
    linear in its parameters (the derivatives are those of unit vectors); that one's principal point
    ``c + d (f_k / f_0 - 1)`` has ``d cx_k / d f_j = dcx (delta_kj / f_0 - delta_j0 f_k / f_0^2)`` (zero for
    ``k = 0``) and ``d cx_k / d dcx = f_k / f_0 - 1``."""
    n_p = len(p)
    if model not in NONLINEAR_MODELS:
        K0 = matrices_from_params(model, np.zeros(n_p), n_frames, aspect)
        return np.array([matrices_from_params(model, e, n_frames, aspect) - K0 for e in np.eye(n_p)])
    f = np.asarray(p[4:], dtype=np.float64)
    G = np.zeros((n_p, n_frames, 3, 3))
    G[0, :, 0, 2] = G[1, :, 1, 2] = 1.0
    G[2, :, 0, 2] = G[3, :, 1, 2] = _zoom(f)
    k = np.arange(n_frames)
    G[4 + k, k, 0, 0], G[4 + k, k, 1, 1] = aspect, 1.0
    dg = np.eye(n_frames) / f[0]  # dg[j, k] = d g_k / d f_j
    dg[0] -= f / f[0] ** 2
    G[4:, :, 0, 2] += p[2] * dg
    G[4:, :, 1, 2] += p[3] * dg
    return G

"""Robust inlier selection for F and H with OpenCV's USAC (MAGSAC scoring, sigma-consensus local
optimisation), seeded from a ``numpy.random.Generator``; our own estimators then refine on the inliers."""

from __future__ import annotations

import cv2
import numpy as np

from ..errors import DegenerateError
from ..reasons import Reason

__all__ = ["usac_inliers"]

MAX_ITERS = 10000
CONFIDENCE = 0.999


def usac_inliers(
    x1: np.ndarray,
    x2: np.ndarray,
    *,
    model: str,
    threshold: float,
    rng: np.random.Generator,
    max_iters: int = MAX_ITERS,
) -> tuple[np.ndarray, np.ndarray]:
    """MAGSAC inliers of ``model`` (``"F"`` or ``"H"``) and OpenCV's matrix, for validated ``(N, 2)`` pairs.

    ``threshold`` is in pixels (OpenCV's Sampson distance for F, transfer error for H). The sampler's seed
    is drawn from ``rng`` (``cv2.UsacParams.randomGeneratorState``: the flag interface ignores
    ``cv2.setRNGSeed``), so a seeded generator gives reproducible inliers. ``max_iters`` caps the samples
    (USAC stops earlier once ``CONFIDENCE`` is reached).
    """
    p = cv2.UsacParams()
    p.score = cv2.SCORE_METHOD_MAGSAC
    p.loMethod = cv2.LOCAL_OPTIM_SIGMA
    p.threshold = float(threshold)
    p.confidence = CONFIDENCE
    p.maxIterations = int(max_iters)
    p.randomGeneratorState = int(rng.integers(0, 2**31 - 1))
    a = np.ascontiguousarray(x1, dtype=np.float64)
    b = np.ascontiguousarray(x2, dtype=np.float64)
    try:
        if model == "F":
            M, mask = cv2.findFundamentalMat(a, b, p)
        else:
            M, mask = cv2.findHomography(a, b, p)
    except cv2.error as exc:  # OpenCV refuses some near-degenerate samples outright
        raise DegenerateError(
            f"robust {model} estimation failed: {exc.msg.strip()}", code=Reason.DEGENERATE_GEOMETRY
        ) from None
    if M is None or mask is None or M.shape != (3, 3):
        raise DegenerateError(
            f"robust {model} estimation found no model supported by the matches", code=Reason.RANDOM_MATCHES
        )
    return mask.ravel().astype(bool), np.asarray(M, dtype=np.float64)

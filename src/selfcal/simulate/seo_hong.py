"""The Seo–Hong simulation protocol: a camera rotating about its centre with per-frame intrinsics (focal length,
aspect ratio and principal point may change frame by frame, zero skew), scene points as directions, Gaussian
pixel noise; the paper's Table 1 protocol and a zoom sequence of 10+ frames.

Convention: frame k sees a direction ``d`` (frame-0 camera coordinates) at ``x_k ~ K_k R_k d`` with ``R_0 = I``, so
``x_k ~ H_k x_0`` with ``H_k = K_k R_k K_0^-1``; rotations are built as ``Rz(roll) Rx(tilt) Ry(pan)`` (degrees,
the convention of :mod:`selfcal.rotating.angles`, whose ``pan_tilt_roll`` reads them back). Pixels as OpenCV.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from .._validate import as_rng
from ..camera import Intrinsics
from ..errors import InputError

__all__ = [
    "SH_IMAGE_SIZE",
    "SH_TABLE1",
    "RotatingScene",
    "rotating_scene",
    "table1_scene",
    "ZoomProfile",
    "VIDEO_ZOOM",
    "zoom_sequence",
    "zoom_stream",
]

SH_IMAGE_SIZE = (640, 480)
# Table 1 of the paper: truth, then (mean, std) of f0, f1, u, v, rx, ry, rz per noise level (px).
SH_TABLE1 = {
    "truth": {"f0": 1000.0, "f1": 1100.0, "u": 330.0, "v": 230.0, "rx": 10.0, "ry": 10.0, "rz": 0.0},
    0.5: {
        "mean": {"f0": 1001.4, "f1": 1101.7, "u": 328.6, "v": 228.3, "rx": 9.96, "ry": 9.99, "rz": -0.01},
        "std": {"f0": 15.0, "f1": 16.9, "u": 9.0, "v": 9.5, "rx": 0.22, "ry": 0.19, "rz": 0.07},
    },
    0.7: {
        "mean": {"f0": 997.2, "f1": 1097.0, "u": 331.7, "v": 231.6, "rx": 10.05, "ry": 10.01, "rz": -0.02},
        "std": {"f0": 21.9, "f1": 23.8, "u": 13.4, "v": 13.0, "rx": 0.28, "ry": 0.25, "rz": 0.08},
    },
    1.0: {
        "mean": {"f0": 1005.1, "f1": 1106.5, "u": 330.3, "v": 229.0, "rx": 9.95, "ry": 10.06, "rz": -0.01},
        "std": {"f0": 44.7, "f1": 49.5, "u": 19.3, "v": 22.8, "rx": 0.43, "ry": 0.40, "rz": 0.11},
    },
}


@dataclass(frozen=True)
class RotatingScene:
    """``V`` frames of ``N`` scene directions: ``observations[k, j] ~ K_k R_k directions[j]``, NaN where unseen.

    ``observations`` are noisy, ``observations_true`` noise-free; ``rotations[0]`` is the identity.
    """

    intrinsics: tuple
    rotations: np.ndarray  # (V, 3, 3)
    directions: np.ndarray  # (N, 3), unit
    observations: np.ndarray  # (V, N, 2)
    observations_true: np.ndarray  # (V, N, 2)
    image_size: tuple[int, int]
    noise: float

    @property
    def n_frames(self) -> int:
        return len(self.intrinsics)

    def homography(self, i: int, j: int) -> np.ndarray:
        """True ``H`` with ``x_j ~ H x_i``, unit Frobenius norm."""
        Ki, Kj = self.intrinsics[i].K, self.intrinsics[j].K
        H = Kj @ self.rotations[j] @ self.rotations[i].T @ np.linalg.inv(Ki)
        return H / np.linalg.norm(H)

    def homographies(self) -> np.ndarray:
        """``(V - 1, 3, 3)`` true homographies frame 0 -> k, k = 1..V-1."""
        return np.array([self.homography(0, k) for k in range(1, self.n_frames)])

    def matches(self, i: int, j: int, *, noisy: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """``(x_i, x_j)`` of the points seen in both frames."""
        obs = self.observations if noisy else self.observations_true
        ok = np.isfinite(obs[i, :, 0]) & np.isfinite(obs[j, :, 0])
        return obs[i, ok], obs[j, ok]


def _rotation(pan, tilt, roll) -> np.ndarray:
    """``Rz(roll) @ Rx(tilt) @ Ry(pan)`` (degrees): written here, not imported from ``selfcal.rotating``, so that
    the simulator stays below the estimators it feeds (``tests/simulate`` checks the two conventions agree)."""
    return Rotation.from_euler("ZXY", [roll, tilt, pan], degrees=True).as_matrix()


def _project(K: Intrinsics, R, d, image_size):
    Xc = d @ R.T
    x = np.full((len(d), 2), np.nan)
    front = Xc[:, 2] > 1e-9
    x[front] = K.project(Xc[front])
    w, h = image_size
    inside = front & (x[:, 0] >= 0) & (x[:, 0] <= w - 1) & (x[:, 1] >= 0) & (x[:, 1] <= h - 1)
    x[~inside] = np.nan
    return x


def rotating_scene(
    rng=None,
    *,
    intrinsics,
    rotations,
    n_points: int = 100,
    noise: float = 0.0,
    image_size: tuple[int, int] = SH_IMAGE_SIZE,
    visible_in: str = "all",
) -> RotatingScene:
    """Scene directions seen by a rotating camera with per-frame ``intrinsics`` and ``rotations`` (V, 3, 3).

    ``visible_in="all"``: ``n_points`` directions seen in every frame (drawn uniformly over frame 0's image);
    ``"sequence"``: ``n_points`` directions drawn over each frame's image, kept where seen by two frames or more
    (a panning sequence). ``noise``: standard deviation of Gaussian pixel noise on each coordinate.

    Examples
    --------
    >>> from selfcal.simulate import rotating_scene
    >>> from selfcal import Intrinsics
    >>> from selfcal.rotating import rotation_from_pan_tilt_roll
    >>> K = Intrinsics(800, 800, 320, 240)
    >>> s = rotating_scene(0, intrinsics=[K, K], rotations=[rotation_from_pan_tilt_roll(0, 0),
    ...                    rotation_from_pan_tilt_roll(5, 2)], n_points=50)
    >>> s.matches(0, 1)[0].shape
    (50, 2)
    """
    rng = as_rng(rng)
    intr = tuple(intrinsics)
    R = np.asarray(rotations, dtype=np.float64)
    if len(intr) < 2 or R.shape != (len(intr), 3, 3):
        raise InputError(
            f"need matching intrinsics and rotations for 2 or more frames, got {len(intr)} and {R.shape}"
        )
    if n_points < 1:
        raise InputError(f"n_points must be positive, got {n_points}")
    if visible_in not in ("all", "sequence"):
        raise InputError(f"visible_in must be 'all' or 'sequence', got {visible_in!r}")
    w, h = image_size
    sources = [0] if visible_in == "all" else range(len(intr))
    dirs = []
    for k in sources:
        need, got, tries = n_points, [], 0
        while need > 0:
            tries += 1
            if tries > 200:
                raise InputError("the frames overlap too little: too few directions are seen in every frame")
            px = rng.uniform([0, 0], [w - 1, h - 1], size=(4 * n_points, 2))
            d = intr[k].normalize(px)
            d = np.hstack([d, np.ones((len(d), 1))]) @ R[k]  # R_k^T applied to each row
            if visible_in == "all":
                seen = np.all(
                    [np.isfinite(_project(intr[v], R[v], d, image_size)[:, 0]) for v in range(len(intr))], 0
                )
            else:
                seen = np.ones(len(d), dtype=bool)
            got.append(d[seen][:need])
            need -= len(got[-1])
        dirs.append(np.vstack(got))
    d = np.vstack(dirs)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    obs_true = np.array([_project(intr[v], R[v], d, image_size) for v in range(len(intr))])
    if visible_in == "sequence":
        keep = np.isfinite(obs_true[..., 0]).sum(axis=0) >= 2
        d, obs_true = d[keep], obs_true[:, keep]
    obs = obs_true + (rng.normal(scale=noise, size=obs_true.shape) if noise > 0 else 0.0)
    return RotatingScene(intr, R, d, obs, obs_true, tuple(image_size), float(noise))


def table1_scene(rng=None, *, noise: float = 0.5, n_points: int = 100) -> RotatingScene:
    """The paper's Table 1 protocol: 640x480, f0 = 1000, f1 = 1100, principal point (330, 230), aspect 1, a
    rotation of 10 degrees about x and 10 about y (``R = Rx(10) Ry(10)``), ``n_points`` matches, pixel noise."""
    t = SH_TABLE1["truth"]
    K0 = Intrinsics(t["f0"], t["f0"], t["u"], t["v"])
    K1 = Intrinsics(t["f1"], t["f1"], t["u"], t["v"])
    R1 = _rotation(t["ry"], t["rx"], t["rz"])
    return rotating_scene(rng, intrinsics=[K0, K1], rotations=[np.eye(3), R1], n_points=n_points, noise=noise)


@dataclass(frozen=True)
class ZoomProfile:
    """The schedule of a broadcast-style zoom: focal from ``f_start`` to ``zoom * f_start`` in geometric steps
    (``fx = aspect * fy``), principal point on a random walk of ``pp_drift`` px per frame from the image centre,
    a steady pan of ``pan_deg`` per frame, a tilt oscillating by ``tilt_deg`` and a random roll of
    ``roll_deg`` (standard deviation)."""

    n_frames: int = 12
    f_start: float = 800.0
    zoom: float = 2.0
    aspect: float = 1.0
    pp_drift: float = 3.0
    pan_deg: float = 4.0
    tilt_deg: float = 2.0
    roll_deg: float = 0.3
    image_size: tuple[int, int] = (1280, 720)

    def __post_init__(self):
        if self.n_frames < 2:
            raise InputError(f"n_frames must be at least 2, got {self.n_frames}")

    def frames(self, rng):
        """Per-frame ``(Intrinsics, R)``, one frame at a time (frame 0: image centre, ``R = I``)."""
        w, h = self.image_size
        pp = np.array([(w - 1) / 2, (h - 1) / 2])
        for i in range(self.n_frames):
            if i:
                pp = pp + rng.normal(scale=self.pp_drift, size=2)
            fk = self.f_start * self.zoom ** (i / (self.n_frames - 1))
            roll = self.roll_deg * rng.normal() if i else 0.0
            R = _rotation(self.pan_deg * i, self.tilt_deg * np.sin(0.7 * i), roll)
            yield Intrinsics(self.aspect * fk, fk, *pp), R


# A video-rate zoom: small steps between frames.
VIDEO_ZOOM = {
    "n_frames": 300,
    "f_start": 1000.0,
    "pp_drift": 0.5,
    "pan_deg": 0.5,
    "tilt_deg": 0.5,
    "roll_deg": 0.05,
}


def zoom_sequence(rng=None, *, n_points: int = 150, noise: float = 0.5, **profile) -> RotatingScene:
    """A zoom sequence (:class:`ZoomProfile`; ``profile`` overrides its fields, default 12 frames, 1280x720,
    focal 800 -> 1600) with ``n_points`` directions born in every frame, Gaussian pixel ``noise``.

    Examples
    --------
    >>> from selfcal.simulate import zoom_sequence
    >>> z = zoom_sequence(0, n_frames=10, zoom=2.0)
    >>> round(z.intrinsics[-1].fy / z.intrinsics[0].fy, 6)
    2.0
    """
    rng = as_rng(rng)
    prof = ZoomProfile(**profile)
    sched = list(prof.frames(rng))
    return rotating_scene(
        rng,
        intrinsics=[k for k, _ in sched],
        rotations=[r for _, r in sched],
        n_points=n_points,
        noise=noise,
        image_size=prof.image_size,
        visible_in="sequence",
    )


def zoom_stream(rng=None, *, n_points: int = 300, noise: float = 0.5, **profile):
    """A long zoom as a stream (constant memory): yields ``(K_k, R_k, x_prev, x_cur)`` for k = 1..n_frames-1,
    ``n_points`` frame-to-frame matches drawn over frame k-1 (kept where frame k sees them), noisy.

    ``profile`` overrides :data:`VIDEO_ZOOM` (300 frames, 0.5 degree steps, focal 1000 -> 2000) and then the
    :class:`ZoomProfile` defaults. Frame 0 (not yielded) has focal ``f_start``, the image centre, ``R = I``.
    """
    rng = as_rng(rng)
    prof = ZoomProfile(**{**VIDEO_ZOOM, **profile})
    w, h = prof.image_size
    sched = prof.frames(rng)
    K_prev, R_prev = next(sched)
    for K, R in sched:
        px = rng.uniform([0, 0], [w - 1, h - 1], size=(n_points, 2))
        d = np.hstack([K_prev.normalize(px), np.ones((n_points, 1))]) @ R_prev  # rows R_prev^T ray
        x = _project(K, R, d, prof.image_size)
        ok = np.isfinite(x[:, 0])
        a, b = px[ok], x[ok]
        if noise > 0:
            a = a + rng.normal(scale=noise, size=a.shape)
            b = b + rng.normal(scale=noise, size=b.shape)
        yield K, R, a, b
        K_prev, R_prev = K, R

"""Scenes shared by the motion tests: a point cloud seen by cameras on given poses (x ~ K (R X + t))."""

from __future__ import annotations

import numpy as np
import pytest

from selfcal.linalg import rotation_from_rotvec
from selfcal.simulate import lf_intrinsics

CENTRE = np.array([0.0, 0.0, 8.0])


def _look_at(C, roll=0.0):
    """Rotation of a camera at ``C`` looking at the cloud centre (world y up), rolled by ``roll`` radians."""
    z = CENTRE - C
    z = z / np.linalg.norm(z)
    x = np.cross([0.0, 1.0, 0.0], z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return rotation_from_rotvec([0.0, 0.0, roll]) @ np.vstack([x, y, z])


def _observe(Rs, ts, *, n=150, noise=0.0, seed=0, K=None):
    """``(V, n, 2)`` pixels of ``n`` points in a 6 m cube around ``CENTRE``, plus the points."""
    K = K or lf_intrinsics()
    rng = np.random.default_rng(seed)
    X = CENTRE + rng.uniform(-3, 3, size=(n, 3))
    obs = np.array([K.project(X @ R.T + t) for R, t in zip(Rs, ts, strict=True)])
    if noise:
        obs = obs + rng.normal(scale=noise, size=obs.shape)
    return obs, X


@pytest.fixture
def ring():
    """Planar motion: four cameras on a horizontal circle about the cloud, rotation axes all vertical."""
    Rs, ts = [], []
    for a in np.deg2rad([0.0, 20.0, 40.0, 60.0]):
        R = rotation_from_rotvec([0.0, a, 0.0])
        C = CENTRE - R.T @ np.array([0.0, 0.0, 8.0])
        Rs.append(R)
        ts.append(-R @ C)
    return np.array(Rs), np.array(ts)


@pytest.fixture
def general_poses():
    """Five cameras at well spread centres (up to 3 m) looking at the cloud with some roll."""
    rng = np.random.default_rng(7)
    Rs, ts = [np.eye(3)], [np.zeros(3)]
    for _ in range(4):
        d = rng.normal(size=3)
        C = rng.uniform(2.0, 3.0) * d / np.linalg.norm(d)
        R = _look_at(C, rng.uniform(-0.3, 0.3))
        Rs.append(R)
        ts.append(-R @ C)
    return np.array(Rs), np.array(ts)


@pytest.fixture
def look_at():
    return _look_at


@pytest.fixture
def observe():
    return _observe


def _ring_of_cameras(n_views=8, *, span_deg=150.0, jitter_deg=0.0, tilt=0.2, seed=0):
    """Cameras on a horizontal circle of radius 8 m about the cloud, on a mount tilted by ``tilt`` radians
    turning about the world vertical (``R_v = M Q_v``: planar motion); ``jitter_deg`` perturbs each rotation
    (degrees) and height (``jitter_deg / 10`` m) to make it only close to critical. Poses relative to view 0."""
    rng = np.random.default_rng(seed)
    M = rotation_from_rotvec([tilt, 0.0, 0.0])
    Rs, ts = [], []
    for a in np.deg2rad(np.linspace(0.0, span_deg, n_views)):
        Q = rotation_from_rotvec([0.0, a, 0.0])
        J = rotation_from_rotvec(rng.normal(scale=np.deg2rad(jitter_deg), size=3))
        C = CENTRE - Q.T @ np.array([0.0, 0.0, 8.0]) + [0.0, rng.normal(scale=0.1 * jitter_deg), 0.0]
        R = M @ Q @ J
        Rs.append(R)
        ts.append(-R @ C)
    R0, t0 = Rs[0], ts[0]
    return (
        np.array([R @ R0.T for R in Rs]),
        np.array([t - R @ R0.T @ t0 for R, t in zip(Rs, ts, strict=True)]),
    )


@pytest.fixture
def ring_of_cameras():
    return _ring_of_cameras

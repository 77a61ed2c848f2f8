"""A video: keyframes along the image motion (:func:`selfcal.pipeline.tracks.keyframes`), their features
detected and matched as images' are (:func:`selfcal.pipeline.stages.features.video_keyframes`), and a moving
camera's clip right (within 1 %) or refused at every ``--every`` from 1 to 6 (issues 11 and 13; the walk of
benchmarks/video.py, slow)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import cv2
import numpy as np
import pytest

from selfcal import SelfCalError, calibrate
from selfcal.pipeline import CalibrateOptions, resolve_inputs, stages
from selfcal.pipeline.progress import Progress
from selfcal.pipeline.tracks import MAX_KEYFRAMES, keyframes

BENCHMARK = Path(__file__).resolve().parents[2] / "benchmarks" / "video.py"


def _shared(obs, a, b) -> float:
    """The fraction of frame a's tracks that frame b sees."""
    seen = np.all(np.isfinite(obs), axis=2)
    return np.sum(seen[a] & seen[b]) / np.sum(seen[a])


def test_keyframes_keep_neighbours_overlapping_and_skip_a_still_camera():
    # 60 frames, 1 px of motion each; three groups of tracks, each seen for 24 frames (overlapping by 4)
    V, n = 60, 50
    obs = np.full((V, 3 * n, 2), np.nan)
    for g, first in enumerate((0, 20, 40)):
        frames = np.arange(first, min(first + 24, V))
        obs[frames, g * n : (g + 1) * n, 0] = frames[:, None] + np.arange(n)
        obs[frames, g * n : (g + 1) * n, 1] = g
    keys = keyframes(obs, max_keyframes=3)
    assert keys[0] == 0 and keys[-1] == V - 1 and len(keys) > 3  # the overlap rule adds keyframes
    assert all(_shared(obs, a, b) >= 0.5 for a, b in zip(keys, keys[1:], strict=False))
    # by motion alone (tracks seen throughout), evenly spaced; a still end adds nothing
    x = np.r_[np.arange(40.0), np.full(20, 39.0)]
    still = np.stack([x, np.zeros(V)], axis=1)[:, None, :]
    assert keyframes(still, max_keyframes=5).tolist() == [0, 10, 20, 30, 39]
    assert keyframes(still[:5]).tolist() == [0, 1, 2, 3, 4]  # a short clip: every frame


def _texture_clip(path: Path, n_frames: int, still_from: int) -> None:
    """A textured plane panned across, then still: ``n_frames`` MJPG frames of 200x150."""
    rng = np.random.default_rng(3)
    tex = cv2.GaussianBlur((rng.random((300, 500)) * 255).astype(np.uint8), (0, 0), 1.5)
    tex = cv2.normalize(tex, None, 0, 255, cv2.NORM_MINMAX)
    vw = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 10, (200, 150))
    for k in range(n_frames):
        dx = 4.0 * min(k, still_from)
        M = np.array([[1.0, 0, -20 - dx], [0, 1.0, -30 - 0.5 * dx]])
        vw.write(cv2.cvtColor(cv2.warpAffine(tex, M, (200, 150), flags=cv2.INTER_CUBIC), cv2.COLOR_GRAY2BGR))
    vw.release()


def test_video_is_calibrated_from_keyframes_with_the_feature_options(tmp_path):
    path = tmp_path / "clip.avi"
    _texture_clip(path, 45, still_from=30)
    reasons: list[str] = []
    opts = CalibrateOptions.from_flat(features="orb").check()
    corr, feats, thumbs, _ = stages.features.video_keyframes(
        resolve_inputs(path), opts, Progress(False), reasons
    )
    frames = [int(n.split("#")[1]) for n in corr.names]
    assert frames[0] == 0 and 8 <= len(frames) <= MAX_KEYFRAMES
    assert frames == sorted(frames) and frames[-1] <= 31  # the still end gives no keyframe
    gaps = np.diff(frames)
    assert gaps.max() - gaps.min() <= 1  # evenly spaced along the (uniform) motion
    assert len(feats) == len(thumbs) == len(frames) and {f.method for f in feats} == {"orb"}
    assert corr.keypoints[0].shape[1] == 2 and corr.image_size == (200, 150)
    assert reasons == [
        f"a video: {len(frames)} keyframes of the 45 frames read, spaced along the image motion that KLT tracks "
        "measure (a frame that adds little motion to the last keyframe is skipped), their features matched "
        "between neighbouring keyframes"
    ]


@pytest.fixture(scope="module")
def walk(tmp_path_factory):
    """benchmarks/video.py's walk, seed 0: 48 frames of 640x480, f 576, mp4v."""
    spec = importlib.util.spec_from_file_location("video_benchmark", BENCHMARK)
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    path = tmp_path_factory.mktemp("video") / "walk0.mp4"
    bench.clip(0, path)
    return path, bench.K_TRUE


@pytest.mark.slow  # ~6 min of CPU: six calibrations of the 48-frame clip (benchmarks/video.py measures 3 seeds)
@pytest.mark.parametrize("every", [1, 2, 3, 4, 5, 6])
def test_moving_video_is_right_or_refused_at_every_every(walk, every):
    path, K = walk
    try:
        r = calibrate(path, every=every, progress=False)
    except SelfCalError:
        return  # refused: allowed, never wrong
    assert r.method == "moving"
    for name in ("fx", "fy"):
        assert abs(getattr(r.intrinsics, name) / getattr(K, name) - 1) < 0.01, (name, r.intrinsics)
    read = len(range(0, 48, every))
    assert 5 <= len(r.input["used"]) <= min(read, MAX_KEYFRAMES)
    assert r.reasons[0].startswith("a video: ") and f"keyframes of the {read} frames read" in r.reasons[0]

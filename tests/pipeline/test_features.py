"""SIFT/ORB features, ratio test + mutual check, and KLT tracks, against the renderer's true geometry."""

from __future__ import annotations

import json
from concurrent.futures import ThreadPoolExecutor

import cv2
import numpy as np
import pytest

from selfcal import DegenerateError, InputError
from selfcal.pipeline import CalibrateOptions, detect, klt_tracks, match, resolve_inputs, stages
from selfcal.pipeline.features import FLANN_ABOVE
from selfcal.pipeline.progress import Progress
from selfcal.pipeline.stages.features import mention_skipped, unused_options
from selfcal.reasons import Note, Reason


def epipolar_distance(F, x1, x2):
    h1 = np.c_[x1, np.ones(len(x1))]
    h2 = np.c_[x2, np.ones(len(x2))]
    l2 = h1 @ F.T
    return np.abs(np.sum(l2 * h2, axis=1)) / np.hypot(l2[:, 0], l2[:, 1])


@pytest.mark.parametrize("method, min_matches, med, frac", [("sift", 300, 0.5, 0.9), ("orb", 100, 1.0, 0.75)])
def test_matches_satisfy_true_epipolar_geometry(moving_seq, method, min_matches, med, frac):
    f0, f1 = (detect(moving_seq.images[v], method=method) for v in (0, 1))
    m = match(f0, f1)
    assert len(m) >= min_matches
    d = epipolar_distance(moving_seq.fundamental(0, 1), f0.xy[m[:, 0]], f1.xy[m[:, 1]])
    assert np.median(d) < med
    assert np.mean(d < 2.0) > frac


def test_ratio_and_mutual_check_beat_plain_opencv_matching(moving_seq):
    f0, f1 = (detect(moving_seq.images[v]) for v in (0, 1))
    ours = match(f0, f1)
    plain = cv2.BFMatcher(cv2.NORM_L2).match(
        f0.descriptors.astype(np.float32), f1.descriptors.astype(np.float32)
    )
    pm = np.array([[m.queryIdx, m.trainIdx] for m in plain])
    F = moving_seq.fundamental(0, 1)
    good = lambda mm: np.mean(epipolar_distance(F, f0.xy[mm[:, 0]], f1.xy[mm[:, 1]]) < 2.0)
    assert good(ours) > good(pm) + 0.1
    # each keypoint used once: the mutual check makes the matching one-to-one
    assert len(np.unique(ours[:, 1])) == len(ours)


def test_mutual_check_on_kept_targets_equals_the_full_reverse_search(moving_seq):
    # few enough descriptors for the exact brute-force matcher in both directions
    f0, f1 = (detect(moving_seq.images[v], max_features=600) for v in (0, 1))
    d0, d1 = (f.descriptors.astype(np.float32) for f in (f0, f1))
    bf = cv2.BFMatcher(cv2.NORM_L2)
    fwd = bf.knnMatch(d0, d1, k=2)
    back = {m[0].queryIdx: m[0].trainIdx for m in bf.knnMatch(d1, d0, k=1)}
    full = [
        (m[0].queryIdx, m[0].trainIdx)
        for m in fwd
        if m[0].distance < 0.8 * m[1].distance and back[m[0].trainIdx] == m[0].queryIdx
    ]
    assert len(full) > 100
    np.testing.assert_array_equal(match(f0, f1), np.array(sorted(full)))


def test_downscaled_detection_returns_full_resolution_pixels(moving_seq):
    f0, f1 = (detect(moving_seq.images[v], max_side=320) for v in (0, 1))
    assert f0.image_size == (640, 480)
    m = match(f0, f1)
    d = epipolar_distance(moving_seq.fundamental(0, 1), f0.xy[m[:, 0]], f1.xy[m[:, 1]])
    assert len(m) > 50 and np.median(d) < 1.0


def test_blank_image_has_no_features():
    f = detect(np.full((64, 64), 128, np.uint8))
    assert len(f) == 0 and f.descriptors.shape == (0, 128)
    assert match(f, f).shape == (0, 2)


def test_bad_input():
    with pytest.raises(InputError, match="uint8 grayscale"):
        detect(np.zeros((32, 32)))
    with pytest.raises(InputError, match="feature method"):
        detect(np.zeros((32, 32), np.uint8), method="surf")
    img = (np.random.default_rng(0).random((64, 64)) * 255).astype(np.uint8)
    with pytest.raises(InputError, match="cannot match orb"):
        match(detect(img, method="orb"), detect(img))
    with pytest.raises(InputError, match="ratio"):
        match(detect(img), detect(img), ratio=1.5)


def test_klt_follows_a_known_subpixel_shift(rng):
    tex = cv2.GaussianBlur((rng.random((260, 340)) * 255).astype(np.uint8), (0, 0), 2.0)
    tex = cv2.normalize(tex, None, 0, 255, cv2.NORM_MINMAX)
    shifts = np.array([[1.3 * k, 0.6 * k] for k in range(6)])
    frames = []
    for k, (dx, dy) in enumerate(shifts):
        M = np.array([[1.0, 0, 20 + dx], [0, 1.0, 20 + dy]])
        frames.append(
            (
                f"f{k}",
                cv2.warpAffine(tex, M, (280, 200), flags=cv2.INTER_CUBIC, borderMode=cv2.BORDER_REFLECT),
            )
        )
    tracks, names, size = klt_tracks(iter(frames), max_corners=300)
    assert names == [n for n, _ in frames] and size == (280, 200)
    full = np.all(np.isfinite(tracks), axis=(0, 2))
    assert full.sum() > 100
    motion = tracks[:, full] - tracks[0, full]
    err = np.linalg.norm(motion - shifts[:, None, :], axis=2)
    assert np.median(err) < 0.1


def test_klt_rejects_changing_frame_size():
    a = np.zeros((50, 60), np.uint8)
    with pytest.raises(InputError, match="differs from the first"):
        klt_tracks(iter([("a", a), ("b", np.zeros((40, 60), np.uint8))]))
    with pytest.raises(InputError, match="no frames"):
        klt_tracks(iter([]))


def _stage(inputs, **options):
    """The feature stage alone, on ``inputs``, with ``options`` (flat names)."""
    opts = CalibrateOptions.from_flat(**options).check()
    return stages.features.run(resolve_inputs(inputs), opts, np.random.default_rng(0), Progress(False))


def test_image_size_must_agree_with_the_images(tmp_path, moving_small):
    paths = []
    for k in range(2):
        paths.append(tmp_path / f"v{k}.png")
        cv2.imwrite(str(paths[-1]), moving_small.images[k])
    with pytest.raises(
        InputError, match=r"v0\.png: the first read\) are 400x300, image_size=\(640, 480\) says 640x480"
    ):
        _stage(paths, image_size=(640, 480))
    fs = _stage(paths, image_size=(400, 300))
    assert fs.correspondences.image_size == (400, 300) and fs.warnings == ()


def test_options_the_input_does_not_use_are_noted(tmp_path, moving_small):
    obs = moving_small.observations_true[:2]
    ok = np.all(np.isfinite(obs), axis=(0, 2))
    p = tmp_path / "m.json"
    p.write_text(json.dumps({"image_size": [400, 300], "tracks": obs[:, ok].transpose(1, 0, 2).tolist()}))
    assert _stage(p).warnings == ()
    (note,) = _stage(p, features="orb", every=2).warnings
    assert note.code is Reason.UNUSED_OPTION and note.parameters == ("features", "every")
    assert note == "the correspondences are given (no image is read): features, every not used"
    # a video's keyframes are detected and matched as images are: the feature options apply
    assert (
        unused_options("video", CalibrateOptions.from_flat(features="orb", max_features=100, every=3)) is None
    )
    video = unused_options("video", CalibrateOptions.from_flat(recursive=True))
    assert video.parameters == ("recursive",) and "a video is one file" in video
    assert unused_options("images", CalibrateOptions.from_flat(features="orb")) is None


def test_skipped_files_are_named_in_a_later_refusal(tmp_path, moving_small):
    good, cut = tmp_path / "a.png", tmp_path / "b.png"
    cv2.imwrite(str(good), moving_small.images[0])
    cv2.imwrite(str(cut), moving_small.images[1])
    cut.write_bytes(cut.read_bytes()[:500])
    # one usable image goes on alone (to its lens, by its straight lines): the skipped file is noted
    fs = _stage([good, cut])
    assert fs.correspondences.n_views == 1 and "skipped b.png: truncated PNG" in fs.skipped[0]
    exc = DegenerateError("fx is undetermined", code=Reason.UNDETERMINED_PARAMETER, parameters=("fx",))
    skipped = (Note(Reason.SKIPPED_INPUT, "skipped b.png: truncated PNG (no IEND chunk)"),)
    out = mention_skipped(exc, skipped)
    assert (
        type(out) is DegenerateError
        and out.code is Reason.UNDETERMINED_PARAMETER
        and out.parameters == ("fx",)
    )
    assert str(out) == "fx is undetermined (skipped b.png: truncated PNG (no IEND chunk))"
    assert mention_skipped(exc, ()) is exc


def test_matching_in_blocks_on_an_executor_is_matching_pair_by_pair(moving_seq, monkeypatch):
    # blocks of 2 views: (0, 1) alone, then (0, 2) and (1, 2), view 2's kd-trees built once for both
    monkeypatch.setattr(stages.features, "BLOCK_VIEWS", 2)
    feats = [detect(moving_seq.images[v], max_features=1500) for v in range(3)]
    assert min(len(f) for f in feats) > FLANN_ABOVE  # the trees are used, and reused
    pairs = [(0, 1), (0, 2), (1, 2)]
    one_by_one = [match(feats[i], feats[j]) for i, j in pairs]
    with ThreadPoolExecutor(2) as pool:
        blocked = list(stages.features.match_in_blocks(feats, pairs, pool))
    assert min(len(m) for m in one_by_one) > 150
    for a, b in zip(one_by_one, blocked, strict=True):
        np.testing.assert_array_equal(a, b)


def test_images_read_on_an_executor_are_the_serial_ones(tmp_path, moving_small):
    # every image read and detected by its task: the same features, skipped files and max_frames as serial
    for k, img in enumerate(moving_small.images):
        cv2.imwrite(str(tmp_path / f"{k}.png"), img)
    (tmp_path / "0b.png").write_bytes((tmp_path / "1.png").read_bytes()[:500])  # truncated
    cv2.imwrite(str(tmp_path / "0c.png"), moving_small.images[0][:200])  # another size
    source = resolve_inputs(tmp_path)
    opts = CalibrateOptions.from_flat(max_frames=4).check()
    runs = []
    for executor in (None, ThreadPoolExecutor(2)):
        notes: list = []
        runs.append((stages.features.image_features(source, opts, Progress(False), notes, executor), notes))
    (serial, notes), (parallel, pool_notes) = runs
    assert serial[0].names == parallel[0].names == ("0.png", "1.png", "2.png")  # read: 0, 0c, 1, 2
    assert notes == pool_notes and [n.code for n in notes] == [Reason.SKIPPED_INPUT] * 2
    assert "0b.png: truncated PNG" in notes[0] and "0c.png: size 400x200 differs" in notes[1]
    for a, b in zip(serial[0].keypoints, parallel[0].keypoints, strict=True):
        assert len(a) > 100
        np.testing.assert_array_equal(a, b)
    for a, b in zip(serial[2], parallel[2], strict=True):
        np.testing.assert_array_equal(a, b)  # thumbnails

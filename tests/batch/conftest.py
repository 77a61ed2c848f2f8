"""The batch's sequences, made once per session: a panning and zooming camera (``rotating_sequence``, 3 views of
320x240, zoom 1x -> 1.3x, f = 224 px at frame 0) rendered once, then

- ``pan0`` .. ``pan4``: its correspondences (tracks) with Gaussian noise of 0.3 px, each of its own seed;
- ``imgs``: its rendered images, a folder of PNGs (features and matching by the pipeline);
- ``corrupt``: a truncated JSON file (``calibrate`` raises ``InputError``: status ``failed``);
- ``still``: a camera that does not move, every view the first (refused: status ``refused``).

Each calibrates in well under a second on its own; the whole set costs about 1.5 s to make.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import pytest

from selfcal.simulate import rotating_sequence

TRUE_FX = 224.0
SIZE = (320, 240)


def write_tracks(observations: np.ndarray, path: Path) -> Path:
    """A ``(V, N, 2)`` array (NaN where unseen) as a correspondence file of tracks."""
    tracks = [
        [None if np.isnan(v[0]) else [float(v[0]), float(v[1])] for v in observations[:, n]]
        for n in range(observations.shape[1])
    ]
    path.write_text(json.dumps({"image_size": list(SIZE), "tracks": tracks}))
    return path


@dataclass(frozen=True)
class Inputs:
    folder: Path
    paths: dict  # name -> path

    def __getitem__(self, name: str) -> Path:
        return self.paths[name]

    @property
    def all(self) -> list[Path]:
        return list(self.paths.values())

    @property
    def expected(self) -> dict:
        """name -> the status the batch must give it."""
        return {name: {"corrupt": "failed", "still": "refused"}.get(name, "ok") for name in self.paths}


@pytest.fixture(scope="session")
def inputs(tmp_path_factory) -> Inputs:
    d = tmp_path_factory.mktemp("sequences")
    seq = rotating_sequence(0, n_views=3, n_points=150, zoom=(1.0, 1.3), image_size=SIZE)
    assert seq.intrinsics[0].fx == pytest.approx(TRUE_FX)
    paths = {}
    for k in range(5):
        noise = np.random.default_rng(100 + k).normal(0, 0.3, seq.observations.shape)
        paths[f"pan{k}"] = write_tracks(seq.observations + noise, d / f"pan{k}.json")
    (d / "imgs").mkdir()
    for k, img in enumerate(seq.images):
        cv2.imwrite(str(d / "imgs" / f"{k}.png"), img)
    paths["imgs"] = d / "imgs"
    paths["corrupt"] = d / "corrupt.json"
    paths["corrupt"].write_text(json.dumps({"image_size": list(SIZE), "tracks": []})[:30])
    still = np.repeat(seq.observations[:1], 3, axis=0)
    paths["still"] = write_tracks(still, d / "still.json")
    return Inputs(d, paths)

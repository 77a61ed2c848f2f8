"""Peak memory of the pipeline's image stage on many large photos (issue 11: 100 x 12 MP, goal under 2 GB).

Writes ``N`` 4000x3000 JPEGs (rendered views of ``selfcal.simulate.moving_sequence`` upscaled, quality 90) to
``--folder`` (kept for reruns), then runs the image stage of ``selfcal.calibrate`` on them in this process:
reading, SIFT features (on the 2400 px copy the pipeline detects on), matching of the candidate pairs (a
100-view set is matched with its 6 neighbours and every 6th view with view 0) and each pair's robust two-view
geometry. Prints the peak resident set size (``ru_maxrss``) and the time. The full calibration of the same set
is ``benchmarks/pipeline.py --memory N`` (the moving path on 100 views takes far longer).

    python benchmarks/memory.py [N] [--folder DIR]
"""

from __future__ import annotations

import argparse
import json
import resource
import sys
import time
from pathlib import Path

import cv2
import numpy as np

from selfcal.pipeline.inputs import resolve_inputs
from selfcal.pipeline.options import CalibrateOptions
from selfcal.pipeline.progress import Progress
from selfcal.pipeline.stages import features
from selfcal.simulate import moving_sequence


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("n", type=int, nargs="?", default=100)
    ap.add_argument("--folder", type=Path, default=Path("/tmp/selfcal-memory"))
    a = ap.parse_args(argv)
    a.folder.mkdir(parents=True, exist_ok=True)
    if len(list(a.folder.glob("im*.jpg"))) < a.n:
        seq = moving_sequence(7, n_views=12)
        for k in range(a.n):
            big = cv2.resize(seq.images[k % 12], (4000, 3000), interpolation=cv2.INTER_CUBIC)
            cv2.imwrite(str(a.folder / f"im{k:03d}.jpg"), big, [cv2.IMWRITE_JPEG_QUALITY, 90])
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    t0 = time.perf_counter()
    files = sorted(a.folder.glob("im*.jpg"))[: a.n]
    with Progress(enabled=False) as bar:
        stage = features.run(resolve_inputs(files), CalibrateOptions(), np.random.default_rng(0), bar)
    print(json.dumps({
        "images": a.n, "megapixels": 12.0, "stage": "read + features + matching + pair geometry",
        "pairs": len(stage.pairs), "peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        "before_mb": before, "seconds": time.perf_counter() - t0,
    }))  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())

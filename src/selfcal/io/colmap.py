"""COLMAP interchange: the text model (``cameras.txt``, ``images.txt``, ``points3D.txt``) that
``pycolmap.Reconstruction`` reads — writer from a ``CalibrationResult`` and reader — and a reader of the matches in a
COLMAP database, so that users with their own matcher can feed correspondences.

Conventions: COLMAP puts the centre of the top-left pixel at ``(0.5, 0.5)``, selfcal (like OpenCV) at ``(0, 0)``, so
principal points and keypoints are shifted by +0.5 px on writing and -0.5 px on reading (COLMAP's radial models
distort the normalised coordinates ``(x - cx) / f``, which the shift leaves unchanged). COLMAP's pose of an image,
``(qw, qx, qy, qz, tx, ty, tz)``, maps world to camera, ``x ~ K (R X + t)``, as selfcal's does. COLMAP has no skew:
a non-zero skew is dropped, and said so in a comment of ``cameras.txt``.

Image names: unique (:func:`selfcal.io.calibration_json.pose_names`: the file name, or the path under the folder the
images share where two folders hold the same file name, as COLMAP names images under its image folder). COLMAP
reads an image's name in ``images.txt`` up to the first space (``pycolmap.Reconstruction`` reads
``holiday 1.jpg`` as ``holiday``), so a name is written with ``%``, spaces and other white space percent-encoded
(``holiday%201.jpg``), said in a comment of ``images.txt``; the reader decodes it, and takes the name as the rest
of the line (the name other tools write with spaces). Names that repeat in an ``images.txt`` are refused.
"""

from __future__ import annotations

import re
import sqlite3
from dataclasses import dataclass, field
from pathlib import Path
from urllib.parse import unquote

import numpy as np
from scipy.spatial.transform import Rotation

from ..camera import Intrinsics
from ..distortion.sampling import best_opencv
from ..errors import InputError
from ..lens import FISHEYE, LensModel, distort, fisheye_project
from ..records import CalibrationResult
from ..report.views import posed_views, radial_lens
from .atomic import write_atomically
from .calibration_json import checked_poses, pose_names

__all__ = [
    "COLMAP_FILES",
    "colmap_camera",
    "colmap_name",
    "colmap_text",
    "write_colmap",
    "ColmapCamera",
    "ColmapImage",
    "ColmapModel",
    "read_colmap_model",
    "read_colmap_matches",
]

COLMAP_FILES = ("cameras.txt", "images.txt", "points3D.txt")
_SHIFT = 0.5
#: Where (fx, fy, cx, cy) sit in each COLMAP model's parameter list (one shared f for the SIMPLE_/RADIAL models).
_FOCAL_LAYOUT = {
    "SIMPLE_PINHOLE": (0, 0, 1, 2),
    "SIMPLE_RADIAL": (0, 0, 1, 2),
    "RADIAL": (0, 0, 1, 2),
    "SIMPLE_RADIAL_FISHEYE": (0, 0, 1, 2),
    "RADIAL_FISHEYE": (0, 0, 1, 2),
    "SIMPLE_DIVISION": (0, 0, 1, 2),
    "SIMPLE_FISHEYE": (0, 0, 1, 2),
    "PINHOLE": (0, 1, 2, 3),
    "OPENCV": (0, 1, 2, 3),
    "OPENCV_FISHEYE": (0, 1, 2, 3),
    "FULL_OPENCV": (0, 1, 2, 3),
    "FOV": (0, 1, 2, 3),
    "THIN_PRISM_FISHEYE": (0, 1, 2, 3),
    "RAD_TAN_THIN_PRISM_FISHEYE": (0, 1, 2, 3),
    "DIVISION": (0, 1, 2, 3),
    "FISHEYE": (0, 1, 2, 3),
    "EUCM": (0, 1, 2, 3),
}


def colmap_camera(
    intr: Intrinsics, distortion=None, lens: LensModel | None = None
) -> tuple[str, list[float]]:
    """COLMAP model name and parameters (COLMAP pixel convention) for ``intr`` with a radial ``lens``
    (:class:`selfcal.lens.LensModel`) or a general ``distortion`` (``RadialModel``); the lens wins when both are
    given.

    - a lens that distorts: ``SIMPLE_RADIAL`` (f, cx, cy, k1) or ``RADIAL`` (f, cx, cy, k1, k2) when ``fx == fy``
      (COLMAP ties them), else ``OPENCV`` (fx, fy, cx, cy, k1, k2, p1 = p2 = 0), and ``FULL_OPENCV`` (the
      tangential and rational terms zero) for a ``k3``: the same function, exactly; an ``OPENCV_FISHEYE`` lens
      as ``OPENCV_FISHEYE`` (fx, fy, cx, cy, k1..k4), exactly;
    - a ``distortion``: the best OpenCV fit (:func:`selfcal.distortion.sampling.best_opencv`) as ``OPENCV``
      (k1, k2, p1, p2 when k3 = 0), ``FULL_OPENCV`` (k3 and zero rational terms) or ``OPENCV_FISHEYE`` (k1..k4);
    - neither (or a ``PINHOLE`` lens): ``PINHOLE``.

    Examples
    --------
    >>> colmap_camera(Intrinsics(500, 510, 319.5, 239.5))
    ('PINHOLE', [500.0, 510.0, 320.0, 240.0])
    >>> colmap_camera(Intrinsics(500, 500, 319.5, 239.5), lens=LensModel("SIMPLE_RADIAL", (-0.1,)))
    ('SIMPLE_RADIAL', [500.0, 320.0, 240.0, -0.1])
    >>> colmap_camera(Intrinsics(500, 510, 319.5, 239.5), lens=LensModel("SIMPLE_RADIAL", (-0.1,)))
    ('OPENCV', [500.0, 510.0, 320.0, 240.0, -0.1, 0.0, 0.0, 0.0])
    """
    fx, fy, cx, cy = intr.fx, intr.fy, intr.cx + _SHIFT, intr.cy + _SHIFT
    if lens is not None and lens.model == FISHEYE:
        return FISHEYE, [fx, fy, cx, cy, *lens.params]
    if lens is not None and lens.model != "PINHOLE":
        k1, k2, _, _, k3 = lens.opencv
        if k3 != 0.0:
            return "FULL_OPENCV", [fx, fy, cx, cy, k1, k2, 0.0, 0.0, k3, 0.0, 0.0, 0.0]
        if fx != fy:
            return "OPENCV", [fx, fy, cx, cy, k1, k2, 0.0, 0.0]
        return lens.model, [fx, cx, cy, *lens.params]
    if distortion is None:
        return "PINHOLE", [fx, fy, cx, cy]
    best = best_opencv(distortion, fx)
    k = [float(v) for v in best.coeffs]
    if best.kind == "fisheye":
        return "OPENCV_FISHEYE", [fx, fy, cx, cy, *k]
    if k[4] == 0.0:
        return "OPENCV", [fx, fy, cx, cy, *k[:4]]
    return "FULL_OPENCV", [fx, fy, cx, cy, *k, 0.0, 0.0, 0.0]


#: What a name in ``images.txt`` cannot hold as itself: ``%`` (the escape) and anything COLMAP splits fields at.
_UNSAFE = re.compile(r"[%\s]")


def colmap_name(name: str) -> str:
    """``name`` as ``images.txt`` holds it: ``%`` and white space percent-encoded, since COLMAP reads a name up
    to its first space; :func:`read_colmap_model` decodes it.

    >>> colmap_name("holiday 1.jpg"), colmap_name("day1/IMG_0001.jpg")
    ('holiday%201.jpg', 'day1/IMG_0001.jpg')
    """
    return _UNSAFE.sub(lambda m: "".join(f"%{b:02X}" for b in m.group().encode("utf-8")), name)


def _fmt(values) -> str:
    return " ".join(repr(float(v)) for v in values)


def _posed_observations(result: CalibrationResult, n_poses: int, pts) -> np.ndarray | None:
    """The rows of ``diagnostics.observations`` of the posed views, ``(n_poses, N, 2)``; ``None`` when there
    are none or they do not match the points and poses (tracks that cannot be written consistently)."""
    obs = result.diagnostics.observations
    if obs is None or pts is None:
        return None
    obs = np.asarray(obs, dtype=np.float64)
    if obs.ndim != 3 or obs.shape[1:] != (len(pts), 2):
        return None
    if obs.shape[0] != n_poses:
        views = posed_views(result)
        if views is None or obs.shape[0] != len(result.diagnostics.names):
            return None
        obs = obs[views]
    return obs


def _reprojection_error(K: np.ndarray, lens: LensModel | None, Xc: np.ndarray, x: np.ndarray) -> float:
    """Pixel distance from ``x`` to the camera-frame point ``Xc`` seen through ``K`` and ``lens`` (0 behind a
    lens that is not a fisheye: a fisheye images rays past 90 degrees)."""
    if lens is not None and lens.model == FISHEYE:
        xn = fisheye_project(Xc, lens.params)
    elif Xc[2] <= 0:
        return 0.0
    else:
        xn = Xc[:2] / Xc[2]
        if lens is not None:
            xn = distort(xn, lens.params)
    p = K @ np.r_[xn, 1.0]
    return float(np.hypot(*(p[:2] - x)))


def colmap_text(result: CalibrationResult) -> dict[str, str]:
    """The three COLMAP text files of ``result`` as ``{file name: text}``.

    Cameras: one, or one per frame of a zooming camera (``result.frames``). Images: one per pose, named by
    :func:`selfcal.io.calibration_json.pose_names`. Points: ``result.points`` (grey: selfcal keeps no colours)
    with their tracks from ``result.diagnostics.observations`` (``(V, N, 2)``, NaN where unseen; its rows are
    the views of ``diagnostics.names`` or the posed views); each point's error is its mean reprojection error
    over the track, through the lens (:func:`selfcal.report.views.radial_lens`) where there is one.
    """
    w, h = (int(v) for v in result.image_size)
    intr = list(result.frames) if result.frames is not None else [result.intrinsics]
    cams = [
        "# Camera list with one line of data per camera:",
        "#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]",
    ]
    if any(abs(i.skew) > 1e-9 * abs(i.fx) for i in intr):
        cams.append(f"# note: COLMAP has no skew; selfcal's skew {intr[0].skew:.6g} px is dropped")
    cams.append(f"# Number of cameras: {len(intr)}")
    lens = radial_lens(result)
    # a zoom whose lens follows the focal: each frame's camera carries its own lens
    per_frame = result.frame_lenses if lens is not None and result.frame_lenses is not None else None
    for cid, i in enumerate(intr, start=1):
        model, params = colmap_camera(i, result.distortion, lens if per_frame is None else per_frame[cid - 1])
        cams.append(f"{cid} {model} {w} {h} {_fmt(params)}")

    poses = checked_poses(result)
    V = len(poses)
    names = [colmap_name(n) for n in pose_names(result)]
    pts = None if result.points is None else np.asarray(result.points, dtype=np.float64).reshape(-1, 3)
    obs = _posed_observations(result, V, pts)
    cam_of = (lambda v: v + 1) if len(intr) == V else (lambda v: 1)

    good = np.zeros(0, bool) if pts is None else np.all(np.isfinite(pts), axis=1)
    tracks: dict[int, list[tuple[int, int]]] = {j: [] for j in np.flatnonzero(good)}
    errors: dict[int, list[float]] = {j: [] for j in tracks}
    image_lines = []
    for v, ((R, t), name) in enumerate(zip(poses, names, strict=True)):
        qx, qy, qz, qw = Rotation.from_matrix(R).as_quat()
        q = np.array([qw, qx, qy, qz]) * (1 if qw >= 0 else -1)
        image_lines.append(f"{v + 1} {_fmt(q)} {_fmt(t)} {cam_of(v)} {name}")
        row = []
        if obs is not None:
            seen = np.flatnonzero(np.all(np.isfinite(obs[v]), axis=1))
            K = intr[cam_of(v) - 1].K
            for idx, j in enumerate(seen):
                x = obs[v, j]
                pid = j + 1 if good[j] else -1
                row.append(f"{_fmt(x + _SHIFT)} {pid}")
                if good[j]:
                    tracks[j].append((v + 1, idx))
                    errors[j].append(_reprojection_error(K, lens, R @ pts[j] + t, x))
        image_lines.append(" ".join(row))
    n_obs = sum(len(tr) for tr in tracks.values())
    imgs = [
        "# Image list with two lines of data per image:",
        "#   IMAGE_ID, QW, QX, QY, QZ, TX, TY, TZ, CAMERA_ID, NAME",
        "#   POINTS2D[] as (X, Y, POINT3D_ID)",
        f"# Number of images: {V}, mean observations per image: {n_obs / V if V else 0}",
    ]
    if any(_UNSAFE.search(n) for n in pose_names(result)):
        imgs.append(
            "# note: NAME has %, spaces and other white space percent-encoded (COLMAP splits at spaces)"
        )
    imgs.extend(image_lines)
    points = [
        "# 3D point list with one line of data per point:",
        "#   POINT3D_ID, X, Y, Z, R, G, B, ERROR, TRACK[]",
    ]
    points.append(f"# Number of points: {len(tracks)}")
    for j, tr in tracks.items():
        err = float(np.mean(errors[j])) if errors[j] else 0.0
        track = " ".join(f"{i} {k}" for i, k in tr)
        points.append(f"{j + 1} {_fmt(pts[j])} 128 128 128 {err!r} {track}".rstrip())
    return {
        name: "\n".join(lines) + "\n" for name, lines in zip(COLMAP_FILES, (cams, imgs, points), strict=True)
    }


def write_colmap(result: CalibrationResult, directory, *, force: bool = False) -> list[Path]:
    """Write ``cameras.txt``, ``images.txt``, ``points3D.txt`` into ``directory`` atomically (all or none).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from selfcal.records import CalibrationResult, Configuration
    >>> r = CalibrationResult(Intrinsics(800, 800, 320, 240), (640, 480), "moving", Configuration.GENERAL)
    >>> [p.name for p in write_colmap(r, pathlib.Path(tempfile.mkdtemp()) / "colmap")]
    ['cameras.txt', 'images.txt', 'points3D.txt']
    """
    d = Path(directory)
    return write_atomically({d / n: text for n, text in colmap_text(result).items()}, force=force)


# ------------------------------------------------------------------------------------------------ readers
@dataclass(frozen=True)
class ColmapCamera:
    """A COLMAP camera: ``model`` name, ``params`` as in the file (COLMAP convention) and ``intrinsics``
    (selfcal convention, pixel centres at integers). ``extra`` are the distortion parameters."""

    camera_id: int
    model: str
    width: int
    height: int
    params: np.ndarray
    intrinsics: Intrinsics
    extra: np.ndarray

    @property
    def lens(self) -> LensModel | None:
        """The radial lens of ``SIMPLE_PINHOLE`` / ``PINHOLE`` (``PINHOLE``), ``SIMPLE_RADIAL``, ``RADIAL`` and of
        ``OPENCV`` with ``p1 = p2 = 0`` (``RADIAL``), ``FULL_OPENCV`` with only ``k3`` more (``RADIAL3``) and
        ``OPENCV_FISHEYE`` as a :class:`selfcal.lens.LensModel`; ``None`` for the
        other models (not on selfcal's ladder)."""
        if self.model in ("SIMPLE_PINHOLE", "PINHOLE"):
            return LensModel("PINHOLE")
        if self.model in ("SIMPLE_RADIAL", "RADIAL"):
            return LensModel(self.model, tuple(self.extra))
        if self.model == "OPENCV" and len(self.extra) == 4 and not np.any(self.extra[2:]):
            return LensModel("RADIAL", tuple(self.extra[:2]))
        e = self.extra
        if self.model == "FULL_OPENCV" and len(e) == 8 and not np.any(e[2:4]) and not np.any(e[5:]):
            return LensModel("RADIAL3", (e[0], e[1], e[4]))
        if self.model == FISHEYE and len(e) == 4:
            return LensModel(FISHEYE, tuple(e))
        return None


@dataclass(frozen=True)
class ColmapImage:
    """A registered image: pose ``x ~ K (R X + t)``, keypoints ``xy`` (M, 2) in selfcal's convention and the
    3D point id of each (-1 where none)."""

    image_id: int
    name: str
    camera_id: int
    R: np.ndarray
    t: np.ndarray
    xy: np.ndarray
    point3D_ids: np.ndarray


@dataclass(frozen=True)
class ColmapModel:
    """A COLMAP text model read by :func:`read_colmap_model` (images in file order)."""

    cameras: dict
    images: list
    point_ids: np.ndarray
    points: np.ndarray
    colors: np.ndarray
    errors: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def observations(self) -> np.ndarray:
        """Tracks as ``(V, N, 2)`` pixels (selfcal convention), NaN where point ``n`` is unseen in image ``v``;
        columns follow :attr:`point_ids`, rows :attr:`images`. The layout ``selfcal.motion`` consumes."""
        col = {int(p): n for n, p in enumerate(self.point_ids)}
        out = np.full((len(self.images), len(self.point_ids), 2), np.nan)
        for v, im in enumerate(self.images):
            for x, pid in zip(im.xy, im.point3D_ids, strict=True):
                if pid in col:
                    out[v, col[pid]] = x
        return out


def _data_lines(path: Path) -> list[str]:
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read {path}: {getattr(exc, 'strerror', None) or exc}") from None
    return [ln for ln in text.splitlines() if not ln.lstrip().startswith("#")]


def _numbers(tokens, where: str, kind=float) -> list:
    try:
        out = [kind(t) for t in tokens]
    except ValueError:
        raise InputError(f"{where}: expected numbers, got {' '.join(tokens)!r}") from None
    if kind is float and not np.all(np.isfinite(out)):
        raise InputError(f"{where}: non-finite number in {' '.join(tokens)!r}")
    return out


def read_colmap_model(directory) -> ColmapModel:
    """Read a COLMAP text model (``cameras.txt``, ``images.txt``, ``points3D.txt``) into selfcal's conventions.

    Raises ``InputError`` naming the file and line for a missing file, a malformed line, an unknown camera
    model or an image whose camera is not defined. A binary-only model is refused with the conversion command.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from selfcal.records import CalibrationResult, Configuration
    >>> r = CalibrationResult(Intrinsics(800, 800, 320, 240), (640, 480), "moving", Configuration.GENERAL)
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> _ = write_colmap(r, d)
    >>> read_colmap_model(d).cameras[1].intrinsics == r.intrinsics
    True
    """
    d = Path(directory)
    if not d.is_dir():
        raise InputError(f"COLMAP model directory {d} does not exist")
    missing = [n for n in COLMAP_FILES if not (d / n).is_file()]
    if missing:
        hint = ""
        if (d / "cameras.bin").is_file():
            hint = f" (a binary model: convert it with `colmap model_converter --input_path {d} --output_type TXT`)"
        raise InputError(f"COLMAP model in {d} lacks {', '.join(missing)}{hint}")

    cameras = {}
    for n, line in enumerate(_data_lines(d / "cameras.txt"), start=1):
        tok = line.split()
        if not tok:
            continue
        where = f"cameras.txt data line {n}"
        if len(tok) < 5:
            raise InputError(f"{where}: expected CAMERA_ID MODEL WIDTH HEIGHT PARAMS...")
        cid, w, h = _numbers([tok[0], tok[2], tok[3]], where, int)
        model = tok[1].upper()
        if model not in _FOCAL_LAYOUT:
            raise InputError(f"{where}: unknown camera model {tok[1]!r}")
        p = np.array(_numbers(tok[4:], where))
        ix, iy, icx, icy = _FOCAL_LAYOUT[model]
        if len(p) <= icy:
            raise InputError(f"{where}: {model} needs more parameters than {len(p)}")
        intr = Intrinsics(p[ix], p[iy], p[icx] - _SHIFT, p[icy] - _SHIFT)
        cameras[cid] = ColmapCamera(cid, model, w, h, p, intr, p[icy + 1 :])

    lines = _data_lines(d / "images.txt")
    images = []
    # An image is two lines; the second (its keypoints) may be empty, so blank lines count here.
    while lines and not lines[-1].strip() and len(lines) % 2:
        lines.pop()
    first_line: dict[str, int] = {}
    for n in range(0, len(lines) - 1, 2):
        tok = lines[n].split(None, 9)
        where = f"images.txt image line {n // 2 + 1}"
        if len(tok) < 10:
            raise InputError(f"{where}: expected IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID NAME")
        iid = _numbers(tok[:1], where, int)[0]
        qw, qx, qy, qz, tx, ty, tz = _numbers(tok[1:8], where)
        cid = _numbers(tok[8:9], where, int)[0]
        if cid not in cameras:
            raise InputError(f"{where}: camera {cid} is not in cameras.txt")
        if np.hypot(np.hypot(qw, qx), np.hypot(qy, qz)) == 0:
            raise InputError(f"{where}: the quaternion is zero")
        R = Rotation.from_quat([qx, qy, qz, qw]).as_matrix()
        name = unquote(tok[9].rstrip())
        if name in first_line:
            raise InputError(f"{where}: image name {name!r} repeats image line {first_line[name]}")
        first_line[name] = n // 2 + 1
        pts = lines[n + 1].split()
        if len(pts) % 3:
            raise InputError(f"images.txt points line of image {iid}: expected triples X Y POINT3D_ID")
        arr = np.array(_numbers(pts, where), dtype=np.float64).reshape(-1, 3)
        images.append(
            ColmapImage(
                iid,
                name,
                cid,
                R,
                np.array([tx, ty, tz]),
                arr[:, :2] - _SHIFT,
                arr[:, 2].astype(np.int64),
            )
        )

    ids, xyz, rgb, err = [], [], [], []
    for n, line in enumerate(_data_lines(d / "points3D.txt"), start=1):
        tok = line.split()
        if not tok:
            continue
        where = f"points3D.txt data line {n}"
        if len(tok) < 8:
            raise InputError(f"{where}: expected POINT3D_ID X Y Z R G B ERROR TRACK[]")
        ids.append(_numbers(tok[:1], where, int)[0])
        xyz.append(_numbers(tok[1:4], where))
        color = _numbers(tok[4:7], where, int)
        if not all(0 <= c <= 255 for c in color):
            raise InputError(f"{where}: colour {color} is not within 0..255")
        rgb.append(color)
        err.append(_numbers(tok[7:8], where)[0])
    return ColmapModel(
        cameras,
        images,
        np.array(ids, dtype=np.int64),
        np.array(xyz, dtype=np.float64).reshape(-1, 3),
        np.array(rgb, dtype=np.uint8).reshape(-1, 3),
        np.array(err, dtype=np.float64),
    )


def read_colmap_matches(database, *, verified: bool = True) -> list[dict]:
    """Point matches of every image pair in a COLMAP database (``database.db``), in selfcal's pixel convention.

    Parameters
    ----------
    database : path
    verified : bool, default True
        Use the geometrically verified inlier matches (``two_view_geometries``) where the database has them;
        ``False`` reads the raw ``matches`` table.

    Returns
    -------
    list of dict
        ``{"name1", "name2", "x1" (M, 2), "x2" (M, 2)}`` per pair with at least one match, ``x1[k] <-> x2[k]``.

    Raises
    ------
    InputError
        A file that is not a COLMAP database, or keypoints missing for a matched image.
    """
    path = Path(database)
    if not path.is_file():
        raise InputError(f"COLMAP database {path} does not exist")
    try:
        con = sqlite3.connect(f"file:{path}?mode=ro", uri=True)
        try:
            names = dict(con.execute("SELECT image_id, name FROM images"))
            kps = {}
            for iid, rows, cols, blob in con.execute("SELECT image_id, rows, cols, data FROM keypoints"):
                if rows:
                    kps[iid] = (
                        np.frombuffer(blob, dtype=np.float32).reshape(rows, cols)[:, :2].astype(np.float64)
                    )
            table = "matches"
            if (
                verified
                and con.execute("SELECT COUNT(*) FROM two_view_geometries WHERE rows > 0").fetchone()[0]
            ):
                table = "two_view_geometries"
            pairs = list(con.execute(f"SELECT pair_id, rows, cols, data FROM {table} WHERE rows > 0"))
        finally:
            con.close()
    except sqlite3.DatabaseError as exc:
        raise InputError(f"{path} is not a COLMAP database: {exc}") from None
    out = []
    for pair_id, rows, cols, blob in sorted(pairs):
        i, j = divmod(int(pair_id), 2147483647)
        if i not in kps or j not in kps:
            raise InputError(f"{path}: image {i if i not in kps else j} has matches but no keypoints")
        m = np.frombuffer(blob, dtype=np.uint32).reshape(rows, cols).astype(np.int64)
        if m[:, 0].max() >= len(kps[i]) or m[:, 1].max() >= len(kps[j]):
            raise InputError(f"{path}: matches of images {i}-{j} refer to keypoints that do not exist")
        out.append(
            {
                "name1": names.get(i, str(i)),
                "name2": names.get(j, str(j)),
                "x1": kps[i][m[:, 0]] - _SHIFT,
                "x2": kps[j][m[:, 1]] - _SHIFT,
            }
        )
    return out

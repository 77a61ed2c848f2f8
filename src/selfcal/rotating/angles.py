"""Pan, tilt and roll of a camera rotation, the angles a PTZ or broadcast camera reports.

Convention: ``R`` maps frame-0 camera coordinates to frame-k camera coordinates (``x_k ~ K_k R K_0^-1 x_0``) and
``R = Rz(roll) @ Rx(tilt) @ Ry(pan)``: pan about the camera's y (down) axis, tilt about its x (right) axis, roll
about its optical axis, right-handed, degrees.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

__all__ = ["pan_tilt_roll", "rotation_from_pan_tilt_roll"]


def pan_tilt_roll(R) -> np.ndarray:
    """``(pan, tilt, roll)`` in degrees of a rotation ``R`` (3, 3) or of a stack ``(..., 3, 3)``.

    Examples
    --------
    >>> import numpy as np
    >>> from selfcal.rotating import pan_tilt_roll, rotation_from_pan_tilt_roll
    >>> np.round(pan_tilt_roll(rotation_from_pan_tilt_roll(10.0, -5.0, 1.0)), 6).tolist()
    [10.0, -5.0, 1.0]
    """
    R = np.asarray(R, dtype=np.float64)
    roll, tilt, pan = Rotation.from_matrix(R.reshape(-1, 3, 3)).as_euler("ZXY", degrees=True).T
    return np.stack([pan, tilt, roll], axis=-1).reshape(*R.shape[:-2], 3)


def rotation_from_pan_tilt_roll(pan, tilt, roll=0.0) -> np.ndarray:
    """``Rz(roll) @ Rx(tilt) @ Ry(pan)`` (degrees), shape ``(3, 3)``."""
    return Rotation.from_euler("ZXY", [roll, tilt, pan], degrees=True).as_matrix()

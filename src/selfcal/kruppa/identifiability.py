"""Which intrinsic parameters a set of displacements determines: the singular values of the Jacobian of the
linearised Kruppa constraints (the proportionality errors of every displacement) with respect to the model's
parameters, at a given solution. A (numerically) zero singular value means a direction of parameter space
along which all constraints stay satisfied; the parameters carrying that direction are undetermined. With
noisy F, where no singular value vanishes, :func:`check_determined` reads the same weakness off the
parameters' covariance.

Typical causes (section 3.1 of Luong & Faugeras; Sturm 1997 for the critical motions): displacements that
repeat one another, rotations all about one axis, pure translations.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..camera import Intrinsics
from ..errors import DegenerateError
from ._common import normalization, validate_fundamentals
from .optimize import _model, stacked_errors

__all__ = ["Identifiability", "identifiability", "check_identifiable", "check_determined"]

RTOL = 1e-6  # sigma_min / sigma_max below this: the direction is undetermined
# With noisy F no singular value vanishes; a parameter is then undetermined in practice when its standard
# deviation exceeds the image scale (lengths) or STD_THETA (radians). Measured on 0.5 px simulations: general
# triples give a few px, rotations all about one axis 1000-50000 px on alpha_v.
STD_SCALE = 1.0
STD_THETA = 0.5
WEIGHT = 0.05  # a parameter is named when its share of the null directions exceeds this


@dataclass(frozen=True)
class Identifiability:
    """Singular values (descending) of the constraint Jacobian in normalised parameters, the null directions
    ``(p, k)`` among ``parameter_names``, and the names of the undetermined parameters (those carrying more
    than 5 % of the null directions, largest share first)."""

    singular_values: np.ndarray
    parameter_names: tuple[str, ...]
    null_directions: np.ndarray
    undetermined: tuple[str, ...]

    @property
    def identifiable(self) -> bool:
        return not self.undetermined


def identifiability(
    Fs,
    intrinsics: Intrinsics,
    *,
    zero_skew: bool = False,
    principal_point=None,
    image_size=None,
    rtol: float = RTOL,
) -> Identifiability:
    """Singular-value analysis of the Kruppa constraints of ``Fs`` at ``intrinsics``.

    Parameters are normalised (lengths divided by the image scale) so that the singular values compare
    like with like; derivatives are central differences.

    Examples
    --------
    >>> import numpy as np
    >>> from selfcal.simulate import displacements, lf_intrinsics
    >>> from selfcal.kruppa import identifiability
    >>> Fs = [s.F for s in displacements(np.random.default_rng(1), 3)]
    >>> identifiability(Fs, lf_intrinsics(), image_size=(512, 512)).identifiable
    True
    """
    Fs, _ = validate_fundamentals(Fs)
    model = _model(zero_skew, principal_point)
    norm = normalization(Fs, image_size)
    Fn = [norm.fundamental(F) for F in Fs]
    mn = model.normalized(norm)
    p = mn.params(norm.to_normalized(intrinsics))
    J = np.empty((3 * len(Fn), model.size))
    h = 1e-6
    for j in range(model.size):
        d = np.zeros(model.size)
        d[j] = h
        J[:, j] = (stacked_errors(p + d, Fn, mn) - stacked_errors(p - d, Fn, mn)) / (2 * h)
    extra = 1 if model.size == 4 else 0  # eq. (15) removes theta, which the zero-skew model does not carry
    rows = np.vstack([J, np.zeros((max(0, model.size - J.shape[0] - extra), model.size))])
    _, sv, Vt = np.linalg.svd(rows)
    sv = np.concatenate([sv, np.zeros(model.size - len(sv))])
    null = sv <= rtol * max(sv[0], 1e-300)
    N = Vt[null].T if np.any(null) else np.zeros((model.size, 0))
    weight = (N**2).sum(axis=1) if N.size else np.zeros(model.size)
    order = np.argsort(-weight)
    undetermined = tuple(model.names[i] for i in order if weight[i] > WEIGHT)
    return Identifiability(sv, model.names, N, undetermined)


def check_identifiable(Fs, intrinsics: Intrinsics, **kwargs) -> Identifiability:
    """:func:`identifiability`, raising ``DegenerateError`` naming the undetermined parameters."""
    ident = identifiability(Fs, intrinsics, **kwargs)
    if not ident.identifiable:
        sv = ", ".join(f"{v:.2e}" for v in ident.singular_values)
        share = (ident.null_directions**2).sum(axis=1)
        names = ", ".join(
            f"{n} ({100 * share[ident.parameter_names.index(n)] / ident.null_directions.shape[1]:.0f}%)"
            for n in ident.undetermined
        )
        raise DegenerateError(
            f"the displacements leave parameters undetermined: {names} (the linearised Kruppa constraints have "
            f"{ident.null_directions.shape[1]} null direction(s); singular values {sv})"
        )
    return ident


def check_determined(covariance, parameter_names, scale: float, singular_values=None) -> None:
    """Raise ``DegenerateError`` naming the parameters whose standard deviation (from ``covariance``,
    pixels and radians) exceeds ``STD_SCALE * scale`` (``scale``: the image size in pixels) or, for theta,
    ``STD_THETA`` radians: the constraints leave them undetermined in practice (the noisy counterpart of a
    zero singular value). ``covariance=None`` passes.

    Examples
    --------
    >>> import numpy as np
    >>> check_determined(np.diag([4.0, 9.0]), ("alpha_u", "alpha_v"), 512.0)  # 2 px and 3 px: determined
    """
    if covariance is None:
        return
    std = np.sqrt(np.maximum(np.diag(covariance), 0.0))
    limits = [STD_THETA if n == "theta" else STD_SCALE * scale for n in parameter_names]
    bad = [(n, s) for n, s, lim in zip(parameter_names, std, limits, strict=True) if not s <= lim]
    if bad:
        names = ", ".join(f"{n} (std {s:.3g}{' rad' if n == 'theta' else ' px'})" for n, s in bad)
        sv = (
            ""
            if singular_values is None
            else "; singular values " + ", ".join(f"{v:.2e}" for v in singular_values)
        )
        raise DegenerateError(
            f"the displacements leave parameters undetermined: {names}, beyond the image scale {scale:.0f} px "
            f"(the linearised Kruppa constraints are nearly singular{sv})"
        )

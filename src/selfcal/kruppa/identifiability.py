"""Which intrinsic parameters a set of displacements determines: the singular values of the Jacobian of the
linearised Kruppa constraints (the proportionality errors of every displacement) with respect to the model's
parameters, at a given solution. A (numerically) zero singular value means a direction of parameter space
along which all constraints stay satisfied; the parameters carrying that direction are undetermined. With
noisy F, where no singular value vanishes, :func:`check_determined` reads the same weakness off the
parameters' covariance through :mod:`selfcal.determinacy` (the one policy).

Typical causes (section 3.1 of Luong & Faugeras; Sturm 1997 for the critical motions): displacements that
repeat one another, rotations all about one axis, pure translations.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..camera import Intrinsics
from ..determinacy import Determinacy, require_determined
from ..errors import DegenerateError
from ..reasons import Reason
from ..records import stddev_from
from .fundamentals import validate_fundamentals
from .models import model_for
from .normalization import normalization
from .optimize import stacked_errors

__all__ = ["Identifiability", "identifiability", "check_identifiable", "check_determined"]

RTOL = 1e-6  # sigma_min / sigma_max below this: the direction is undetermined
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
    model = model_for(zero_skew, principal_point)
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
            f"{ident.null_directions.shape[1]} null direction(s); singular values {sv})",
            code=Reason.UNDETERMINED_PARAMETER,
            parameters=ident.undetermined,
        )
    return ident


def check_determined(
    covariance, parameter_names, image_size, *, values=None, singular_values=None
) -> dict[str, Determinacy]:
    """The :mod:`selfcal.determinacy` level of each parameter (``{}`` for ``covariance=None``), raising
    ``DegenerateError`` (``Reason.UNDETERMINED_PARAMETER``, the parameters named) when one is ``UNCONSTRAINED``:
    a standard deviation beyond the image's longer side (lengths, focal lengths included) or over 0.5 rad
    (theta), or not finite — the noisy counterpart of a zero singular value. Only the absence of information
    refuses a Kruppa answer: it is a start, which a later stage refines.

    Parameters
    ----------
    covariance : (p, p) array or None
        Of ``parameter_names`` (pixels, radians).
    parameter_names : tuple of str
        Among ``alpha_u, alpha_v, u0, v0, theta``.
    image_size : (width, height)
        The scale of the lengths (the normalisation's square ``(s, s)`` where the image size is unknown).
    values : mapping name -> float, optional
        The estimates (a focal length is its own scale for the weak and undetermined levels).
    singular_values : array, optional
        Of the linearised constraints, quoted in the message.

    Examples
    --------
    >>> import numpy as np
    >>> check_determined(np.diag([4.0, 9.0]), ("alpha_u", "alpha_v"), (512, 512), values={"alpha_u": 640.0})
    {'alpha_u': <Determinacy.DETERMINED: 0>, 'alpha_v': <Determinacy.DETERMINED: 0>}
    >>> check_determined(np.diag([4.0, 600.0**2]), ("alpha_u", "u0"), (512, 512))
    Traceback (most recent call last):
    ...
    selfcal.errors.DegenerateError: the data do not determine u0 (±600 px, over 10% of the image): the displacements leave it unconstrained (the linearised Kruppa constraints are nearly singular)
    """
    if covariance is None:
        return {}
    sv = (
        ""
        if singular_values is None
        else "; singular values " + ", ".join(f"{v:.2e}" for v in singular_values)
    )
    return require_determined(
        stddev_from(covariance, parameter_names),
        {} if values is None else values,
        image_size,
        at_least=Determinacy.UNCONSTRAINED,
        why=f"the displacements leave it unconstrained (the linearised Kruppa constraints are nearly singular{sv})",
    )

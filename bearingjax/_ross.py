"""Export of bearing coefficients to ROSS (`ross-rotordynamics`, optional extra `ross`).

What ROSS cannot carry. A ROSS `BearingElement` has translational coefficients only
(`kxx, kxy, kyx, kyy, kzz` and the same for damping and mass) at one node: no tilt
stiffness, and no coupling between translation and tilt. A ball bearing has both (rows 3-4 of
`BearingCoefficients.stiffness`, from the contact angles and the pitch radius). They are
dropped, with a warning. Consequence: in ROSS the shaft's rocking is restrained only by the
bearings' radial stiffness times their distance from the mass centre. For short spans the
difference is large: for the paper's spindle (80 mm span, face-to-face) the local
translation-tilt coupling of the bearings softens the rocking, so ROSS's rocking modes come out
at 807/895 Hz against bearingjax's 626/714 Hz at 10000 rpm; the radial and axial modes are
unaffected (1989 and 2534 Hz in both). To see the effect, compare with bearingjax's modes with
those rows zeroed (`natural_frequencies_without_tilt`); to keep the tilt stiffness in
ROSS, add it by hand (e.g. a short stiff shaft stub with rotational springs).

Speed tables. ROSS interpolates every coefficient over `frequency` (rad/s) with
`scipy.interpolate.UnivariateSpline` (cubic; `interp1d` for 2-3 points), which *extrapolates*
outside the table without notice. [`bearingjax.to_ross`][] returns an element that warns (default)
or raises when a speed outside the table is asked for.
"""

from __future__ import annotations

import warnings

import numpy as np

from ._coefficients import BearingCoefficients, to_centre
from ._optional import optional_import


class OutsideSpeedTableWarning(UserWarning):
    """A ROSS bearing element was evaluated outside the speed table it was built from."""


def _import_ross():
    return optional_import("ross", "the ROSS export")


_GUARDED = {}


def _guarded_class(ross):
    if "cls" in _GUARDED:
        return _GUARDED["cls"]

    class GuardedBearingElement(ross.BearingElement):
        """A `ross.BearingElement` that refuses (or warns about) speeds outside its table."""

        def _guard(self, frequency):
            lo, hi = getattr(self, "_table_range", (None, None))
            if lo is None or frequency is None:
                return
            f = np.asarray(frequency, float)
            tol = 1e-9 * max(hi, 1.0)
            if np.any(f < lo - tol) or np.any(f > hi + tol):
                msg = (
                    f"ROSS bearing {self.tag!r} evaluated at {np.min(f):.6g}-{np.max(f):.6g} "
                    f"rad/s, outside its speed table {lo:.6g}-{hi:.6g} rad/s (ROSS would "
                    "extrapolate the spline)"
                )
                if self._outside == "raise":
                    raise ValueError(msg)
                warnings.warn(msg, OutsideSpeedTableWarning, stacklevel=3)

        def K(self, frequency):  # noqa: N802 - ROSS's name
            self._guard(frequency)
            return super().K(frequency)

        def C(self, frequency):  # noqa: N802
            self._guard(frequency)
            return super().C(frequency)

    _GUARDED["cls"] = GuardedBearingElement
    return GuardedBearingElement


def to_ross(
    coefficients: BearingCoefficients,
    n: int,
    *,
    tag=None,
    outside: str = "warn",
    guard: bool = True,
    warn_tilt: bool = True,
    **kwargs,
):
    """A `ross.BearingElement` at node `n` with the speed-dependent coefficients.

    **Arguments:**

    - `coefficients`: [`bearingjax.BearingCoefficients`][] (from
      [`bearingjax.bearing_coefficients`][]); its speeds become ROSS's `frequency`
      (rad/s). One speed gives constant coefficients; 2-3 speeds interpolate linearly /
      quadratically; 4 or more by a cubic spline (ROSS's choice).
    - `outside`: `"warn"` (default) or `"raise"` when ROSS evaluates the element at a speed
      outside the table; `guard=False` returns a plain `ross.BearingElement` (no check,
      e.g. to `save` it).
    - `warn_tilt`: warn that the tilt rows (moments) are dropped.
    - other keywords go to `ross.BearingElement` (`n_link`, `scale_factor`, ...).

    **Raises:** `ImportError` naming the extra if ROSS is not installed.
    """
    ross = _import_ross()
    if outside not in ("warn", "raise"):
        raise ValueError(f"outside must be 'warn' or 'raise', got {outside!r}")
    c = coefficients
    if warn_tilt:
        k = np.asarray(c.stiffness)
        dropped = np.max(np.abs(k[:, 3:, :])) if k.size else 0.0
        warnings.warn(
            f"bearing {c.index}: ROSS bearing elements have no tilt stiffness; the "
            f"moment rows are dropped (largest {dropped:.4g} N m/rad or N); the "
            "rocking modes in ROSS are restrained by the radial stiffness only",
            UserWarning,
            stacklevel=2,
        )
    one = len(c.speeds_rpm) == 1
    pick = (lambda a: float(a[0])) if one else (lambda a: np.asarray(a, float))
    args = dict(
        kxx=pick(c.kxx),
        kyy=pick(c.kyy),
        kxy=pick(c.kxy),
        kyx=pick(c.kyx),
        kzz=pick(c.kzz),
        cxx=pick(c.cxx),
        cyy=pick(c.cyy),
        cxy=pick(c.cxy),
        cyx=pick(c.cyx),
        czz=pick(c.czz),
        frequency=None if one else np.asarray(c.speeds, float),
    )
    tag = tag if tag is not None else f"bearingjax bearing {c.index}"
    if not guard:
        return ross.BearingElement(n=n, tag=tag, **args, **kwargs)
    el = _guarded_class(ross)(n=n, tag=tag, **args, **kwargs)
    el._outside = outside
    el._table_range = (None, None) if one else (float(c.speeds.min()), float(c.speeds.max()))
    return el


def natural_frequencies_without_tilt(spindle, coefficients, speed_rpm: float):
    """bearingjax's natural modes of `spindle` at `speed_rpm` with every bearing's tilt rows and
    columns (the part ROSS cannot carry) zeroed, from the coefficients at that speed (which
    must be in the table). **Returns:** list of [`bearingjax.NaturalMode`][]."""
    from ._rotor import _modes_from_matrices

    sp = spindle.with_speed_rpm(float(speed_rpm))
    k = np.zeros((5, 5))
    for c in coefficients:
        i = np.flatnonzero(np.isclose(c.speeds_rpm, speed_rpm, rtol=1e-12, atol=1e-9))
        if i.size == 0:
            raise ValueError(f"speed_rpm = {speed_rpm} is not in the coefficients' table")
        kl = np.array(c.stiffness[i[0]])
        kl[3:, :] = 0.0
        kl[:, 3:] = 0.0
        k += to_centre(kl, c.position)
    m = np.asarray(sp.rotor.mass_matrix)
    g = np.asarray(sp.rotor.gyroscopic_matrix(sp.speed))
    pos = [float(np.asarray(p)) for p in sp.positions]
    return _modes_from_matrices(m, g, k, float(np.asarray(sp.speed)), 0.5 * (max(pos) - min(pos)))

"""The result of a time solve ([`bearingjax.simulate`][]): its samples, channels and codes."""

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from ._custom_types import Array
from ._housing import housed
from ._model import RotorModel
from ._results import RESULTS, is_successful


class SimulationResult(eqx.Module):
    """A time simulation: uniform samples after the transient was discarded (SI units).

    - `ts`: times (s), shape `(n,)`; `dt`: sample interval (s).
    - `q`, `qdot`: rotor displacement `(x, y, z, theta_x, theta_y)` and its rate, `(n, 5)`.
    - `loads`: per bearing `(F_x, F_y, F_z, M_x, M_y)` on the rotor, `(n, bearings, 5)`.
    - `min_contact_load`: smallest ball contact load of each bearing over the record (N,
      `(bearings,)`): how close the bearing came to unloading a ball (0: a ball lost contact).
    - `model`: the [`bearingjax.RotorModel`][] (operating point) it was run at.
    - `steps`, `rejected_steps`: integrator statistics; `rhs_evaluations`: vector-field calls
      (stages x steps + one per output sample).
    - `housing_q`, `housing_qdot`, `housing_qddot`: displacement, velocity and acceleration
      of each housed bearing's housing (`Spindle.housings`, in bearing order), `(n, h, 3)`
      (m, m/s, m/s^2), about its static position; None without housings.
    - `result`: a [`bearingjax.RESULTS`][] code (`successful`; Diffrax's, e.g.
      `max_steps_reached`; `contact_lost` when a ball lost a contact during the record;
      `ball_equilibrium_not_converged`); `success` is `result == successful`. After a
      failure the samples from the failure on are `inf` (Diffrax's convention).
    """

    ts: Array
    q: Array
    qdot: Array
    loads: Array
    min_contact_load: Array
    model: RotorModel
    steps: Array
    rejected_steps: Array
    rhs_evaluations: Array
    result: RESULTS
    housing_q: Array | None = None
    housing_qdot: Array | None = None
    housing_qddot: Array | None = None

    @property
    def success(self):
        return is_successful(self.result)

    def housing_signal(self, bearing: int, quantity: str = "velocity", direction=(1.0, 0.0, 0.0)):
        """What a sensor on bearing `bearing`'s housing reads: its `"displacement"` (m),
        `"velocity"` (m/s) or `"acceleration"` (m/s^2) along `direction` (a vector in
        `(x, y, z)`, normalised here), shape `(n,)`. The housing translates, so every point
        of it reads the same."""
        index = housed(self.model.spindle)
        if bearing not in index:
            raise ValueError(
                f"bearing {bearing} has no housing body (Spindle.housings); housed: {index}"
            )
        arrays = {
            "displacement": self.housing_q,
            "velocity": self.housing_qdot,
            "acceleration": self.housing_qddot,
        }
        if quantity not in arrays:
            raise ValueError(f"quantity must be one of {tuple(arrays)}, got {quantity!r}")
        d = np.asarray(direction, float)
        if d.shape != (3,) or not np.all(np.isfinite(d)) or not np.linalg.norm(d) > 0:
            raise ValueError(f"direction must be a nonzero 3-vector (x, y, z), got {direction!r}")
        return arrays[quantity][:, index.index(bearing)] @ jnp.asarray(d / np.linalg.norm(d))

    @property
    def dt(self):
        return self.ts[1] - self.ts[0]

    def radial_force(self, bearing: int) -> Array:
        """`(F_x, F_y)` of one bearing, `(n, 2)` (N)."""
        return self.loads[:, bearing, :2]

    def axial_force(self, bearing: int) -> Array:
        return self.loads[:, bearing, 2]

    def moment(self, bearing: int) -> Array:
        """`(M_x, M_y)` (N m)."""
        return self.loads[:, bearing, 3:]

    def channels(self) -> dict:
        """Named signals (1-D arrays) for spectra: rotor displacements and per-bearing loads,
        and for each housed bearing `k` its housing's displacement `hx[k], hy[k], hz[k]` (m),
        velocity `hvx[k]...` (m/s) and acceleration `hax[k]...` (m/s^2)."""
        out = {
            "x": self.q[:, 0],
            "y": self.q[:, 1],
            "z": self.q[:, 2],
            "theta_x": self.q[:, 3],
            "theta_y": self.q[:, 4],
        }
        for k in range(self.loads.shape[1]):
            for i, n in enumerate(["Fx", "Fy", "Fz", "Mx", "My"]):
                out[f"{n}[{k}]"] = self.loads[:, k, i]
        for j, k in enumerate(housed(self.model.spindle)):
            arrays = (("", self.housing_q), ("v", self.housing_qdot), ("a", self.housing_qddot))
            for a, arr in arrays:
                for i, n in enumerate("xyz"):
                    out[f"h{a}{n}[{k}]"] = arr[:, j, i]
        return out

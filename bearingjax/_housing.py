"""Outer-ring and housing bodies: where a sensor on a machine's structure sits.

The paper's outer rings are fixed to ground. A [`bearingjax.Housing`][] gives one bearing's
outer ring a body of its own: a mass that translates (`x, y, z`), held to ground by springs and
dampers, radial (the same in `x` and `y`) and axial. The balls act between the rotor's inner
ring and that body, so the bearing sees the rotor's motion *relative* to its housing:

    q_k = (x - u_x, y - u_y, z - u_z, theta_x, theta_y)      (the housing does not tilt),

and the housing moves under the force of the balls on its outer ring:

    m_h u'' + c_h u' + k_h u = F_outer(t) - F_outer,0.

`u` is measured from the housing's static position: `F_outer,0` is the force of the balls on
the outer ring at the operating point (the preload's axial reaction, and under point loads
the static load), which the springs carry there. The operating point, its ball states and the
rotor's static displacement are therefore those of the fixed-ring model, which is the limit of
a rigid, grounded housing (`k_h -> inf`; tests/test_housing.py). The force on the outer ring
is the balls' own outer contact force (with the race-control friction where the outer race
controls), not minus the rotor's: the two differ by the balls' centrifugal forces.

What is modelled and where:

- the time solve ([`bearingjax.simulate`][]): three more degrees of freedom per housed bearing;
  the result's `housing_q`, `housing_qdot`, `housing_qddot` and the channels
  `hx[k], hy[k], hz[k]` (m), `hvx[k]...` (m/s), `hax[k]...` (m/s^2);
  [`bearingjax.SimulationResult.housing_signal`][] at any direction;
- the natural modes ([`bearingjax.natural_frequencies`][]) over rotor and housings, with kind
  `"housing"` where a housing's motion dominates;
- the first-order lines ([`bearingjax.linearise`][], [`bearingjax.linear_response`][]:
  `LinearResponse.housing_q`, the channels `hx[k]`, `hvx[k]`, `hax[k]` ...;
  `bearingjax._housing_linear`) and the spectral engine's second order
  ([`bearingjax.spectral_response`][]: the Hessians in the rotor's and the housing's
  displacement, of the loads on the rotor and the force on the ring);
- the Monte Carlo by every method (`b{k}.housing_velocity_radial/axial.{band}`, the time
  solve's steady levels through the engine) and identification from housing channels by
  every method.

Only a rotating inner ring is supported (the outer ring sits in the housing).
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ._checks import require
from ._custom_types import Array
from ._geometry import real_field
from ._loads import has_point_loads

__all__ = [
    "Housing",
    "check_housings",
    "housed",
    "housed_matrices",
    "housing_slots",
    "relative_q",
]


class Housing(eqx.Module):
    """A body between one bearing's outer ring and ground (SI units).

    **Fields:**

    - `mass`: the moving mass of outer ring and housing (kg), > 0.
    - `radial_stiffness`, `axial_stiffness`: springs to ground (N/m), > 0.
    - `radial_damping`, `axial_damping`: dampers to ground (N s/m), >= 0 (default 0).

    Build one from natural frequencies with [`bearingjax.Housing.from_frequencies`][].
    """

    mass: float | Array = real_field()
    radial_stiffness: float | Array = real_field()
    axial_stiffness: float | Array = real_field()
    radial_damping: float | Array = real_field(default=0.0)
    axial_damping: float | Array = real_field(default=0.0)

    def __check_init__(self):
        require("Housing.mass (kg)", self.mass, 0.0)
        require("Housing.radial_stiffness (N/m)", self.radial_stiffness, 0.0)
        require("Housing.axial_stiffness (N/m)", self.axial_stiffness, 0.0)
        require("Housing.radial_damping (N s/m)", self.radial_damping, 0.0, low_open=False)
        require("Housing.axial_damping (N s/m)", self.axial_damping, 0.0, low_open=False)

    @classmethod
    def from_frequencies(
        cls, mass: float, radial_hz: float, axial_hz: float, damping_ratio: float = 0.02
    ) -> "Housing":
        """A housing of `mass` (kg) whose springs alone (the bearing taken away) ring at
        `radial_hz` and `axial_hz`, with `damping_ratio` of critical damping."""
        require("mass (kg)", mass, 0.0)
        require("radial_hz", radial_hz, 0.0)
        require("axial_hz", axial_hz, 0.0)
        require("damping_ratio", damping_ratio, 0.0, low_open=False)
        kr = mass * (2 * np.pi * radial_hz) ** 2
        ka = mass * (2 * np.pi * axial_hz) ** 2
        return cls(
            mass,
            kr,
            ka,
            2 * damping_ratio * np.sqrt(kr * mass),
            2 * damping_ratio * np.sqrt(ka * mass),
        )

    @property
    def stiffness(self) -> Array:
        """`(k_r, k_r, k_a)` (N/m)."""
        k = jnp.asarray(self.radial_stiffness, float)
        return jnp.stack([k, k, jnp.asarray(self.axial_stiffness, float)])

    @property
    def damping(self) -> Array:
        """`(c_r, c_r, c_a)` (N s/m)."""
        c = jnp.asarray(self.radial_damping, float)
        return jnp.stack([c, c, jnp.asarray(self.axial_damping, float)])


def check_housings(housings, n_bearings: int, rotating: str) -> None:
    """Refuse a `Spindle.housings` that does not fit its bearings, by name."""
    if housings == ():
        return
    if not isinstance(housings, tuple) or len(housings) != n_bearings:
        raise ValueError(
            f"housings must be a tuple with one Housing (or None) per bearing ({n_bearings}), "
            f"got {housings!r}"
        )
    for k, h in enumerate(housings):
        if h is not None and not isinstance(h, Housing):
            raise ValueError(f"housings[{k}] must be a Housing or None, got {type(h).__name__}")
    if rotating != "inner" and any(h is not None for h in housings):
        raise ValueError(
            "housings need rotating='inner' (the outer ring sits in the housing); "
            f"got rotating={rotating!r}"
        )


def housed(spindle) -> tuple:
    """Indices of the bearings that sit in a housing body (static)."""
    return tuple(k for k, h in enumerate(spindle.housings) if h is not None)


def housing_slots(spindle) -> dict:
    """`{bearing index: its housing's row}` in the `(h, ...)` housing arrays (`housing_q`,
    `u`, `housing_preload`), for the housed bearings (static)."""
    return {k: j for j, k in enumerate(housed(spindle))}


def relative_q(q, u):
    """The rotor's displacement `q` `(..., 5)` relative to a housing that translates by `u`
    `(..., 3)`."""
    return q - jnp.concatenate([u, jnp.zeros(u.shape[:-1] + (2,), u.dtype)], axis=-1)


def housing_arrays(spindle):
    """`(mass (h,), stiffness (h, 3), damping (h, 3))` of the housed bearings, in order."""
    hs = [spindle.housings[k] for k in housed(spindle)]
    m = jnp.stack([jnp.asarray(h.mass, float) for h in hs])
    return m, jnp.stack([h.stiffness for h in hs]), jnp.stack([h.damping for h in hs])


@eqx.filter_jit
def _housed_stiffness_jit(model, z0, t):
    from ._dynamics import _housed_loads  # the time solve's load function

    h = len(housed(model.spindle))
    _, k_h, _ = housing_arrays(model.spindle)

    def forces(z):
        u = jnp.reshape(z[5:], (h, 3))
        loads, _, _, fh = _housed_loads(model, t, z[:5], u, None)
        return jnp.concatenate([loads.sum(axis=0), (fh - k_h * u).ravel()])

    return -jax.jacfwd(forces)(z0)


def housed_matrices(spindle):
    """`(M, G, K, q_static, variation, result)` of the rotor with its housing bodies
    (`Spindle.housings`), over `(x, y, z, theta_x, theta_y, u_1, ..., u_h)` (each housing's
    `x, y, z`): the mass and gyroscopic matrices and the stiffness about the static
    equilibrium, by forward-mode AD through the time solve's own load function (the balls
    between rotor and housing, the housings' springs). Under point loads the stiffness is
    averaged over one ball pitch of the cage angle (as `natural_frequencies`), with
    `variation` its largest relative change (None without point loads)."""
    from ._model import prepare  # deferred: the load function is the time solve's
    from ._rotor import _PITCH_SAMPLES

    model = prepare(spindle, throw=False)
    h = len(housed(spindle))
    q = jnp.zeros(5) if model.static_q is None else model.static_q
    z0 = jnp.concatenate([q, jnp.zeros(3 * h)])
    loaded = has_point_loads(spindle.loads)
    cage = float(model.bearings[0].cage_speed)
    z = spindle.bearings[0].n_balls
    times = [0.0]
    if loaded and cage > 0:
        times = [2.0 * np.pi * m / (_PITCH_SAMPLES * z * cage) for m in range(_PITCH_SAMPLES)]
    ks = np.stack([np.asarray(_housed_stiffness_jit(model, z0, jnp.asarray(t))) for t in times])
    k = ks.mean(axis=0)
    variation = float(np.max(np.abs(ks - k)) / np.max(np.abs(k))) if loaded else None
    mass_h, _, _ = housing_arrays(spindle)
    m = np.zeros((5 + 3 * h, 5 + 3 * h))
    g = np.zeros_like(m)
    m[:5, :5] = np.asarray(spindle.rotor.mass_matrix)
    g[:5, :5] = np.asarray(spindle.rotor.gyroscopic_matrix(spindle.speed))
    m[5:, 5:] = np.diag(np.repeat(np.asarray(mass_h), 3))
    return m, g, k, (np.asarray(q) if loaded else None), variation, model.result

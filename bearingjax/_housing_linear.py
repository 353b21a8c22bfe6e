"""The first-order frequency-domain path with housing bodies (`Spindle.housings`).

[`bearingjax.linearise`][] of a spindle with housings differentiates the time solve's own load
function with respect to the rotor's displacement `q`, the housings' displacements `u` and the
per-ball perturbations, for the loads on the rotor *and* the balls' forces on each housed outer
ring. The first-order system is then over rotor and housings,

    M z'' + C z' + K z = F(t),     z = (q, u_1, ..., u_h),

with `K = -d(rotor loads, ring forces - k_h u)/dz`, `M = diag(M_rotor, m_h I)`, `C =
diag(G + C_rotor, c_h)`, and each line's forcing on the rotor (as without housings) and on its
bearing's ring (the ring force's sensitivity to the ball's perturbation, summed over the balls
as the rotor's is: `A_m` with `m = -1, 0, 1`). A rigid housing gives the fixed-ring lines back
(`tests/test_housing.py`). The spectral engine's second order uses the same system (`housed_solve`).
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ._custom_types import Array
from ._housing import housed, housing_arrays


class HousingLinearisation(eqx.Module):
    """What [`bearingjax.LinearModel`][] adds for a spindle with housings (`h` of them):

    - `stiffness`, `mass`, `damping`: `(n, n)` over `(q, u_1, ..., u_h)`, `n = 5 + 3 h`
      (`damping` includes the rotor's gyroscopic matrix);
    - `load_u`: `(bearings, 5, 3 h)`, `d(load of bearing k on the rotor)/du` (a line's load is
      `F - K_k q + load_u u`);
    - `ring_sensitivity`: `(h, 3, 3, 7)`, the `A_m` (`m = -1, 0, 1`) of one ball's force on its
      ring per unit of each perturbation input;
    - `static_forces`: `(h, 3)` the balls' force on each ring at `q0`.
    """

    stiffness: Array
    mass: Array
    damping: Array
    load_u: Array
    ring_sensitivity: Array
    static_forces: Array


def linearise_housings(model, q0, loads_of, zero, ts):
    """`(HousingLinearisation at ts[0], its stiffness at each of ts, rotor Jacobians)` where
    `loads_of(q, u, pert, t)` returns `((loads, ring forces), ((loads, ring forces), ok))`: the
    Jacobians
    in `q`, `u` and the per-ball inputs at the instants `ts`, as `_linearise` takes them
    without housings."""
    sp = model.spindle
    h = len(housed(sp))
    n = 5 + 3 * h
    u0 = jnp.zeros((h, 3))
    jac, ((static, rings), ok) = jax.vmap(
        lambda t: jax.jacfwd(loads_of, argnums=(0, 1, 2), has_aux=True)(q0, u0, zero, t)
    )(ts)
    (jq, ju, jp), (jrq, jru, jrp) = jac
    m_h, k_h, c_h = housing_arrays(sp)

    def full(i):
        k = jnp.zeros((n, n))
        k = k.at[:5, :5].set(-jq[i].sum(axis=0))
        k = k.at[:5, 5:].set(-jnp.reshape(ju[i].sum(axis=0), (5, 3 * h)))
        k = k.at[5:, :5].set(-jnp.reshape(jrq[i], (3 * h, 5)))
        return k.at[5:, 5:].set(-jnp.reshape(jru[i], (3 * h, 3 * h)) + jnp.diag(k_h.ravel()))

    mass = jnp.zeros((n, n)).at[:5, :5].set(sp.rotor.mass_matrix)
    mass = mass.at[5:, 5:].set(jnp.diag(jnp.repeat(m_h, 3)))
    damping = jnp.zeros((n, n)).at[:5, :5].set(model.gyro + model.damping)
    damping = damping.at[5:, 5:].set(jnp.diag(c_h.ravel()))
    rings = []
    m = jnp.arange(-1, 2, dtype=float)
    for j, k in enumerate(housed(sp)):
        z = sp.bearings[k].n_balls
        jk = jrp[k][0][j]  # (3, 7, Z): ring j's force per unit input of each of bearing k's balls
        phi = 2 * np.pi * np.arange(z) / z
        e = jax.lax.complex(jnp.cos(-m[:, None] * phi), jnp.sin(-m[:, None] * phi))
        rings.append(jnp.einsum("mj,icj->mic", e, jk.astype(complex)) / z)  # (3, 3, 7)
    lin = HousingLinearisation(
        stiffness=full(0),
        mass=mass,
        damping=damping,
        load_u=jnp.reshape(ju[0], (len(sp.bearings), 5, 3 * h)),
        ring_sensitivity=jnp.stack(rings),
        static_forces=rings[0],
    )
    return lin, jnp.stack([full(i) for i in range(len(ts))]), (jq, jp), (static, ok)


def housing_channels(res) -> dict:
    """A `LinearResponse`'s housing channels: each housed bearing `k`'s `hx[k]`, `hy[k]`,
    `hz[k]` (m), `hvx[k]` ... (m/s), `hax[k]` ... (m/s^2), complex line amplitudes."""
    w = (2 * jnp.pi) * res.frequencies[..., None]
    iw = jax.lax.complex(jnp.zeros_like(w), w)
    out = {}
    for j, k in enumerate(housed(res.model.spindle)):
        u = res.housing_q[..., j, :]
        for a, arr in (("", u), ("v", iw * u), ("a", iw * iw * u)):
            for i, n in enumerate("xyz"):
                out[f"h{a}{n}[{k}]"] = arr[..., i]
    return out


def housed_forcing(spindle, x):
    """The forcing over rotor and housings `(lines, 5 + 3 h)` of the per-bearing forcing `x`
    `(lines, bearings, 8)` (on the rotor, then on that bearing's ring; the ring part of a
    fixed-ring bearing is ignored): the bearings' sum on the rotor, then each housing's."""
    rings = [x[:, k, 5:8] for k in housed(spindle)]
    return jnp.concatenate([jnp.sum(x[:, :, :5], axis=1)] + rings, axis=1)


def housed_solve(lin, x, w):
    """`(q (lines, 5), u (lines, h, 3), loads (lines, bearings, 5))` of lines with forcing `x`
    `(lines, bearings, 8)` (`housed_forcing`) at angular frequencies `w`."""
    hl = lin.housing
    nl = x.shape[0]
    force = housed_forcing(lin.model.spindle, x)
    wc = w.astype(complex)[:, None, None]
    dyn = (
        hl.stiffness.astype(complex)
        - (wc * wc) * hl.mass.astype(complex)
        + (1j * wc) * hl.damping.astype(complex)
    )
    z = jnp.linalg.solve(dyn, force[..., None])[..., 0]
    q, u = z[:, :5], z[:, 5:]
    loads = (
        x[:, :, :5]
        - jnp.einsum("kij,nj->nki", lin.stiffness.astype(complex), q)
        + jnp.einsum("kij,nj->nki", hl.load_u.astype(complex), u)
    )
    return q, jnp.reshape(u, (nl, -1, 3)), loads


def housed_response(lin, x, w, bearing_of):
    """`housed_solve` of lines with forcing `x` `(lines, 8)`, each from the bearing
    `bearing_of` (static)."""
    nb = len(lin.model.spindle.bearings)
    onehot = np.eye(nb)[np.asarray(bearing_of, int)] if bearing_of else np.zeros((0, nb))
    return housed_solve(lin, jnp.asarray(onehot)[:, :, None].astype(complex) * x[:, None, :], w)

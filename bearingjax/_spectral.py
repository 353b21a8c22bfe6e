"""The steady-state spectral engine: the rotor's steady response to waviness as lines, to second
order in the waviness, without time stepping ([`bearingjax.spectral_response`][]).

Method (a perturbation series; the first order is [`bearingjax.linear_response`][]). Write the
load of bearing `k` on the rotor as the sum over its balls of `L(z_j, psi_j)`, where
`z_j = (q, dp_j)` joins the rotor displacement (5) and ball `j`'s seven
[`bearingjax.internal.ContactPerturbation`][] inputs, and `psi_j = omega_c t + phi_j` its
azimuth. With `q = q0 + q1 + q2 + ...` and the waviness of first order,

    M q2'' + (G + C) q2' + K q2 = sum_k sum_j 1/2 D^2 L(psi_j)[z1_j, z1_j],

with `z1_j = (q1, dp_j)` a sum of lines. The Hessian `D^2 L` is taken by forward-over-forward AD
through the time solve's own load function ([`bearingjax.internal.bearing_loads_at`][]: the ball
equations, Eqs 10-22, whose implicit derivatives are exact to second order). Because the balls
are alike it depends on the azimuth only through rotations: its `dp dp` block is
`sum_{m=-1}^{1} B_m e^{i m psi}`, its `dq dp` block `sum_{m=-2}^{2} C_m e^{i m psi}`, and the
`dq dq` block summed over the balls is constant (`Z >= 4`); the `B_m`, `C_m` are the discrete
Fourier transform of the Hessians of the `Z` balls at two instants half a ball pitch apart (`2 Z`
azimuths; the remainder of that transform is the check that the balls are alike). The product of
two lines `Re(a e^{i nu t}) Re(b e^{i nu' t})` gives lines at `nu + nu'` and `nu - nu'`; summed
over the balls (numerically, so per-ball waviness of any kind is exact) with the rotation's
`e^{i m psi_j}`, each second-order line sits at `m omega_c + nu +- nu'`. These are the sum and
difference lines of Tables 4-5, the harmonics of Table 3 (`*2`), the cage line of the balls'
unequal sizes, and the second-order static shift. Each line's response is `H(omega)` times its
forcing, as at first order.

Housing bodies (`Spindle.housings`). A housed bearing's load depends on the rotor's displacement
relative to its housing, and the housing moves under the balls' force on its outer ring. The
same derivation then holds with `z_j = (q, u_k, dp_j)` and `L` joined by that ring force: the
Hessians are of the 8 outputs (load on the rotor, force on the ring) in `(q, u_k, dp)` (the
same azimuth harmonics: the ring force turns with the ball as the load does), each line's
first-order input is its `(q1, u1_k)`, and each second-order line is solved over rotor and
housings (`_housing_linear.housed_solve`), as the first order is.

Bookkeeping. Every line's angular frequency is an integer combination (its static *key*) of the
base speeds `(omega_i, omega_o, omega_c[k], omega_b[k])`
([`bearingjax.LinearModel.base_speeds`][]); second-order keys are sums and differences of
first-order ones, so lines that coincide for every speed are merged exactly (static unique
keys), products that the ball sum cancels for race waviness (`m + l +- l' != 0 mod Z`) are left
out before they are computed, and every frequency stays a differentiable function of the speed.

Where it holds, and how it says so. The series is in powers of the waviness over the contact
deflection. With `check=True` the engine evaluates the exact equations of motion (the time
solve's vector field, full ball equilibrium) on its own steady state at `CHECK_INSTANTS` instants
spread over many cage turns: the residual force there is of third order, and `residual` is its
RMS over the RMS of the second-order forcing (the size of the next order relative to the last
one kept). Above `series_rtol` the result is `series_not_converged`; a ball whose contact load
falls to 0 at a check instant gives `contact_lost`; a linearisation that depends on the cage
angle gives `linearisation_not_time_invariant` (e.g. a radial load: not covered yet).
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ._config import check_float64
from ._custom_types import Array
from ._dynamics import _housed_loads, bearing_loads_at
from ._housing import housing_arrays, housing_slots
from ._housing_linear import housed_forcing, housed_solve
from ._linear import (
    LinearModel,
    LinearResponse,
    _cis,
    _GivenPerturbation,
    _response,
    linear_response,
    linearise,
)
from ._results import RESULTS, first_failure, is_successful, raise_if_failed
from ._waviness import LINE_FAMILY, RACE_COMPONENTS

OMITS_2 = "every effect of third or higher order in the waviness amplitudes"
CHECK_INSTANTS = 24
SERIES_RTOL = 0.1
_NP = 7  # ContactPerturbation inputs
_RACE_INDEX = {"inner": 0, "outer": 1}


class SecondOrderTerms(eqx.Module):
    """The bearings' second derivatives about `lin.q0`
    (from [`bearingjax.internal.second_order_terms`][]).

    - `pp`: `(bearings, 3, d, 7, 7)` complex `B_m` (`m = -1, 0, 1`): `d^2 L / dp dp` of one ball
      at azimuth `psi` is `sum_m B_m e^{i m psi}` (L the ball's load on the rotor, p its inputs).
    - `qp`: `(bearings, 5, d, d, 7)` complex `C_m` (`m = -2 ... 2`), `[m, load, q_i, p_a]`.
    - `qq`: `(bearings, d, d, d)` `d^2 L_k / dq dq` of the whole bearing `[load, q_i, q_j]`.

    `d = 5`; with housing bodies `d = 8`: the input is `(q, u_k)` (the rotor's displacement,
    bearing k's housing's) and the output `(load on the rotor, force of the balls on the ring)`
    (zero rows and columns for a fixed ring).
    - `variation`: the largest relative departure from that form (balls not alike, a cage-angle
      dependence); `result`: a [`bearingjax.RESULTS`][] code.
    """

    pp: Array
    qp: Array
    qq: Array
    variation: Array
    result: RESULTS


def _dft(samples, psi, ms):
    """`X_m = mean_s X(psi_s) e^{-i m psi_s}` over the leading axis, and the relative remainder."""
    e = _cis(-jnp.asarray(ms, float)[:, None] * psi[None, :])  # (M, S)
    x = samples.astype(complex)
    coef = jnp.einsum("ms,s...->m...", e, x) / psi.shape[0]
    recon = jnp.real(jnp.einsum("ms,m...->s...", jnp.conj(e), coef))
    scale = jnp.maximum(jnp.max(jnp.abs(samples)), 1e-300)
    return coef, jnp.max(jnp.abs(recon - samples)) / scale


@eqx.filter_jit
def _second_order_terms(lin: LinearModel, rtol) -> SecondOrderTerms:
    model, q0 = lin.model, lin.q0
    sp = model.spindle
    zs = [b.n_balls for b in sp.bearings]
    dz = _width(sp)
    slots = housing_slots(sp)

    def loads(qz, pert, t):
        ps = tuple(_GivenPerturbation(p) for p in pert)
        if not slots:
            return bearing_loads_at(model, t, qz, ps)
        # With housings: the input (q, du), du moving every housing alike (a bearing's load
        # depends on its own housing only), the output (load on the rotor, force on its ring).
        u = jnp.broadcast_to(qz[5:], (len(slots), 3))
        ld, ok, _, fh = _housed_loads(model, t, qz[:5], u, ps)
        ring = jnp.stack([fh[slots[k]] if k in slots else jnp.zeros(3) for k in range(len(zs))])
        return jnp.concatenate([ld, ring], axis=1), ok

    z0 = jnp.concatenate([q0, jnp.zeros(dz - 5)])

    def first(u, t):
        # u = (dz, dp): the same input change for every ball; the balls are independent for a
        # given z, so d(ball j's Jacobian)/du is ball j's own second derivative.
        q = z0 + u[:dz]
        pert = tuple(jnp.broadcast_to(u[dz:, None], (_NP, z)) for z in zs)
        (jq, jp), ok = jax.jacfwd(loads, argnums=(0, 1), has_aux=True)(q, pert, t)
        return (jq, jp), ok

    def second(t):
        d, ok = jax.jacfwd(first, has_aux=True)(jnp.zeros(dz + _NP), t)
        return d, ok

    wc = lin.cage_speed
    half = jnp.asarray([np.pi / z for z in zs]) / jnp.where(wc > 0, wc, 1.0)
    half = jnp.where(wc > 0, half, 0.0)
    ts = jnp.concatenate([jnp.zeros(1), half])
    (hq, hp), ok = jax.vmap(second)(ts)  # hq (T, nb, dz, dz, dz+7); hp[k] (T, nb, dz, 7, z, dz+7)
    pp, qp, qq, var = [], [], [], []
    for k, z in enumerate(zs):
        phi = 2 * np.pi * np.arange(z) / z
        psi = jnp.concatenate([jnp.asarray(phi), jnp.asarray(phi) + wc[k] * half[k]])
        h = jnp.concatenate([hp[k][0, k], hp[k][1 + k, k]], axis=2)  # (5, 7, 2z, 12)
        h = jnp.moveaxis(h, 2, 0)  # (2z, dz, 7, dz + 7): [s, load, p_a, u]
        b, rb = _dft(h[..., dz:], psi, (-1, 0, 1))  # (3, dz, 7, 7)
        c, rc = _dft(jnp.swapaxes(h[..., :dz], -1, -2), psi, (-2, -1, 0, 1, 2))  # (5, dz, dz, 7)
        q_0, q_1 = hq[0, k, :, :, :dz], hq[1 + k, k, :, :, :dz]
        rq = jnp.max(jnp.abs(q_1 - q_0)) / jnp.maximum(jnp.max(jnp.abs(q_0)), 1e-300)
        pp.append(0.5 * (b + jnp.swapaxes(b, -1, -2)))
        qp.append(c)
        qq.append(0.5 * (q_0 + jnp.swapaxes(q_0, -1, -2)))
        var.append(jnp.max(jnp.stack([rb, rc, rq])))
    variation = jnp.max(jnp.stack(var))
    pp, qp, qq = jnp.stack(pp), jnp.stack(qp), jnp.stack(qq)
    finite = jnp.all(jnp.isfinite(jnp.abs(pp))) & jnp.all(jnp.isfinite(jnp.abs(qp)))
    result = first_failure(
        (~jnp.all(ok), RESULTS.ball_equilibrium_not_converged),
        (~(finite & jnp.all(jnp.isfinite(qq))), RESULTS.nonfinite_value),
        (~(variation <= rtol), RESULTS.linearisation_not_time_invariant),
    )
    return SecondOrderTerms(pp, qp, qq, variation, result)


def _width(spindle) -> int:
    """The per-bearing width of the second-order terms: 5 (the rotor's `q`, the load on it), or
    with housings 8 (also the housing's `u`, the force on the ring)."""
    return 8 if housing_slots(spindle) else 5


def _check_balls(spindle):
    for k, b in enumerate(spindle.bearings):
        if b.n_balls < 5:
            raise ValueError(
                f"bearing {k} has {b.n_balls} balls; the second-order spectral engine needs >= 5 "
                "(the azimuth harmonics m = -2..2 of a ball's Hessian); use order=1 or simulate"
            )


def second_order_terms(lin: LinearModel, rtol: float = 1e-6) -> SecondOrderTerms:
    """The second derivatives the spectral engine needs, about `lin`'s operating point (once per
    operating point: reuse across waviness samples). `Z >= 5` balls per bearing."""
    _check_balls(lin.model.spindle)
    return _second_order_terms(lin, jnp.asarray(rtol, float))


class SpectralModel(eqx.Module):
    """A [`bearingjax.LinearModel`][] and its [`bearingjax.internal.SecondOrderTerms`][]: what
    [`bearingjax.spectral_response`][] needs, computed once (build with
    [`bearingjax.spectral_model`][])."""

    lin: LinearModel
    terms: SecondOrderTerms
    # Static: base speed index -> the index it is merged into (identical bearings share their
    # cage and spin speeds, so their lines merge exactly and read f_c, f_b).
    alias: tuple = eqx.field(static=True, default=())

    @property
    def model(self):
        return self.lin.model

    @property
    def result(self):
        return first_failure(
            (~is_successful(self.lin.result), self.lin.result),
            (~is_successful(self.terms.result), self.terms.result),
        )


def spectral_model(model, q0=None, rtol: float = 1e-6, throw: bool = True) -> SpectralModel:
    """Linearise `model` (a [`bearingjax.RotorModel`][], [`bearingjax.Spindle`][] or
    [`bearingjax.LinearModel`][]) and take the second derivatives the spectral engine uses.
    `q0`, `rtol`, `throw` as [`bearingjax.linearise`][]."""
    check_float64()
    sp = model.model.spindle if isinstance(model, LinearModel) else getattr(model, "spindle", model)
    _check_balls(sp)
    lin = model if isinstance(model, LinearModel) else linearise(model, q0, rtol, throw)
    terms = second_order_terms(lin, rtol)
    if throw:
        raise_if_failed(terms.result, "spectral_model", detail="(second derivatives)")
    return SpectralModel(lin, terms, _alias(lin))


def _alias(lin: LinearModel) -> tuple:
    """Merge the base speeds of bearings whose cage and spin speeds are equal (concrete values;
    under a transformation none are merged)."""
    nb = len(lin.model.spindle.bearings)
    alias = list(range(2 + 2 * nb))
    try:
        speeds = np.asarray(jnp.stack([lin.cage_speed, lin.spin_speed], axis=-1))
    except jax.errors.TracerArrayConversionError:
        return tuple(alias)
    for k in range(1, nb):
        for j in range(k):
            if np.allclose(speeds[k], speeds[j], rtol=1e-12, atol=0.0):
                alias[2 + 2 * k], alias[3 + 2 * k] = 2 + 2 * j, 3 + 2 * j
                break
    return tuple(alias)


def _fold_keys(keys, alias):
    """Keys with merged base speeds added into the index they merge with."""
    keys = np.asarray(keys, int)
    if not alias:
        return keys
    out = np.zeros_like(keys)
    for i, a in enumerate(alias):
        out[..., a] += keys[..., i]
    return out


# ----------------------------------------------------------------------- line bookkeeping


def _canonical(keys):
    """Sign-normalised keys (first non-zero entry > 0) and where they were flipped."""
    keys = np.asarray(keys, int)
    nz = keys != 0
    first = np.where(nz.any(axis=1), np.argmax(nz, axis=1), 0)
    lead = keys[np.arange(len(keys)), first]
    flip = lead < 0
    return np.where(flip[:, None], -keys, keys), flip


def _p_lines(lin, k, w):
    """Ball inputs of bearing `k` as lines `Re(s_j v e^{i nu t})`: static keys `(N, nbase)`,
    static phase index per line (the `l` of race waviness, whose ball-`j` factor is
    `e^{i l phi_j}`; None where each ball has its own), names, static input directions `v`
    `(N, 7)` and the per-ball complex factors `s` `(N, Z)`."""
    sp = lin.model.spindle
    z = sp.bearings[k].n_balls
    nbase = 2 + 2 * len(sp.bearings)
    phi = jnp.asarray(2 * np.pi * np.arange(z) / z)
    keys, lidx, names, dirs, facs = [], [], [], [], []
    eye = np.eye(_NP)
    for ch, name in enumerate(RACE_COMPONENTS):
        race = getattr(w, name)
        comp = LINE_FAMILY[name]
        for i, order in enumerate(race.orders):
            v = np.zeros(nbase, int)
            v[2 + 2 * k] += order
            v[_RACE_INDEX[comp]] -= order
            keys.append(v)
            lidx.append(order)
            names.append(f"{name} l={order}")
            dirs.append(eye[ch])
            facs.append(race.amplitudes[i].astype(complex) * _cis(race.phases[i] + order * phi))
    bw = w.balls
    for i, order in enumerate(bw.orders):
        v = np.zeros(nbase, int)
        v[3 + 2 * k] += order
        keys.append(v)
        lidx.append(None)
        names.append(f"ball l={order}")
        dirs.append(eye[4] + (-1.0) ** order * eye[5])  # outer contact: (-1)^l
        facs.append(bw.amplitudes[:, i].astype(complex) * _cis(bw.phases[:, i]))
    keys.append(np.zeros(nbase, int))
    lidx.append(None)
    names.append("oversize")
    dirs.append(eye[6])
    facs.append(w.oversize.astype(complex))
    return np.stack(keys), lidx, names, np.stack(dirs), jnp.stack(facs)


def _keep(lidx_a, lidx_b, ms, sign, z):
    """Static mask `(M, Na, Nb)` of the products the ball sum does not cancel: both race lines
    (`e^{i (m + l +- l') phi_j}` sums to 0 unless `m + l +- l' = 0 mod Z`); `lidx_a` None means
    the rotor's lines (no ball phase)."""
    na = 1 if lidx_a is None else len(lidx_a)
    keep = np.ones((len(ms), na, len(lidx_b)), bool)
    for mi, m in enumerate(ms):
        for b, lb in enumerate(lidx_b):
            if lb is None:
                continue
            for a in range(na):
                la = 0 if lidx_a is None else lidx_a[a]
                if la is None:
                    continue
                keep[mi, a, b] = (m + la + sign * lb) % z == 0
    return keep


def _second_order(sm: SpectralModel, waviness, first: LinearResponse):
    """Second-order lines: static keys and sources, forcing `(U, bearings, d)` (unfolded:
    `Re(X e^{i (key . base) t})`; `d` as `SecondOrderTerms`: with housings each bearing's
    forcing on the rotor, then on its ring)."""
    lin, terms = sm.lin, sm.terms
    sp = lin.model.spindle
    nb = len(sp.bearings)
    nbase = 2 + 2 * nb
    dz = _width(sp)
    base = lin.base_speeds()
    k1 = _fold_keys(np.asarray(first.keys, int).reshape(-1, nbase), sm.alias)
    nu1 = jnp.asarray(k1, float) @ base
    # Unfold the first-order lines: Re(Q e^{i nu t}) with nu of either sign; per bearing the
    # input (q, its housing's u) of the second-order terms.
    q1 = jnp.where((nu1 < 0)[:, None], jnp.conj(first.q), first.q)
    slots = housing_slots(sp)
    if slots:
        u1 = jnp.where((nu1 < 0)[:, None, None], jnp.conj(first.housing_q), first.housing_q)
        none = jnp.zeros((q1.shape[0], 3), complex)
        z1 = [jnp.concatenate([q1, u1[:, slots[k]] if k in slots else none], 1) for k in range(nb)]
    else:
        z1 = [q1] * nb
    q_names = [f"{s[0]}[{s[2]}]" for s in first.sources]
    blocks = []  # (keys (C, nbase), amplitudes (C, 5), bearing, description per combo)

    def add(ms, ec, key_a, key_b, names_a, names_b, sign, keep, x, k):
        """The products kept (`keep`, `(M, Na, Nb)`), with amplitudes `x` `(M, Na, Nb, 5)` at
        keys `m e_c + key_a +- key_b`, into `blocks`."""
        keys = (
            np.asarray(ms)[:, None, None, None] * ec
            + key_a[None, :, None, :]
            + sign * key_b[None, None, :, :]
        )
        idx = np.nonzero(keep)
        op = "+" if sign > 0 else "-"
        desc = [
            (f"{names_a[a]} {op} {names_b[b]}", m)
            for m, a, b in zip(np.asarray(ms)[idx[0]], *idx[1:])
        ]
        blocks.append((keys[idx].reshape(-1, nbase), x[idx].reshape(-1, dz), k, desc))

    for k, w in enumerate(waviness):
        z = sp.bearings[k].n_balls
        phi = 2 * np.pi * np.arange(z) / z
        ec = _fold_keys(np.eye(nbase, dtype=int)[2 + 2 * k], sm.alias)
        if w is not None:
            kp, lidx, names, v, c = _p_lines(lin, k, w)
            kp = _fold_keys(kp, sm.alias)
            n = len(names)
            vj = jnp.asarray(v).astype(complex)
            # waviness x waviness (m = -1, 0, 1): B_m[v, v'] (the model's) times the ball sum of
            # the per-ball factors (the sample's).
            ms = (-1, 0, 1)
            e = _cis(jnp.asarray(np.outer(ms, phi)))  # (3, Z)
            g = jnp.einsum("moab,na,pb->mnpo", terms.pp[k], vj, vj)  # (3, n, n, dz)
            for sign in (1, -1):
                c2 = c if sign > 0 else jnp.conj(c)
                keep = _keep(lidx, lidx, ms, sign, z)  # (3, n, n)
                d = jnp.einsum("mj,nj,pj->mnp", e, c, c2)
                x = 0.25 * g * d[..., None]
                add(ms, ec, kp, kp, names, names, sign, keep, x, k)
            # rotor x waviness (m = -2 ... 2), both orders of the product: factor 2.
            ms = (-2, -1, 0, 1, 2)
            e = _cis(jnp.asarray(np.outer(ms, phi)))  # (5, Z)
            cv = jnp.einsum("moia,pa->mpoi", terms.qp[k], vj)  # (5, n, dz, dz)
            for sign in (1, -1):
                c2 = c if sign > 0 else jnp.conj(c)
                s = jnp.einsum("mj,pj->mp", e, c2)  # (5, n)
                keep = _keep(None, lidx, ms, sign, z)  # (5, 1, n)
                keep = np.broadcast_to(keep, (len(ms), len(k1), n))
                x = 0.5 * jnp.einsum("mpoi,ni,mp->mnpo", cv, z1[k], s)
                add(ms, ec, k1, kp, q_names, names, sign, keep, x, k)
        # rotor x rotor: the whole bearing's Hessian (constant in time).
        for sign in (1, -1):
            q2 = z1[k] if sign > 0 else jnp.conj(z1[k])
            x = 0.25 * jnp.einsum("oij,ni,pj->npo", terms.qq[k].astype(complex), z1[k], q2)
            keep = np.ones((1, len(k1), len(k1)), bool)
            add((0,), ec, k1, k1, q_names, q_names, sign, keep, x[None], k)
    if not blocks:
        return np.zeros((0, nbase), int), (), jnp.zeros((0, nb, dz), complex)
    allkeys = np.concatenate([b[0] for b in blocks])
    canon, flip = _canonical(allkeys)
    uniq, first_i, inv = np.unique(canon, axis=0, return_index=True, return_inverse=True)
    inv = inv.reshape(-1)
    descs = [d for b in blocks for d in b[3]]
    out = jnp.zeros((len(uniq), nb, dz), complex)
    start = 0
    for keys, amps, k, _ in blocks:
        sl = slice(start, start + len(keys))
        amps = jnp.where(jnp.asarray(flip[sl])[:, None], jnp.conj(amps), amps)
        out = out.at[inv[sl], k].add(amps)
        start += len(keys)
    blocks_k = np.concatenate([np.full(len(b[0]), b[2]) for b in blocks])
    sources = tuple(
        (
            _key_label(uniq[u], nb, sm.alias),
            "mixed",
            descs[i][0] + (f" (m={descs[i][1]})" if descs[i][1] else ""),
            2,
            int(blocks_k[i]),
            0,
            0,
        )
        for u, i in enumerate(first_i)
    )
    return uniq, sources, out


def _key_label(key, nb, alias=()):
    """`"16f_i-15f_c+f_b"`: the line's frequency as a combination of the race (`f_i`, `f_o`),
    cage and ball-spin frequencies (`[k]` per bearing where bearings differ)."""
    distinct = len({a for a in alias[2:]}) // 2 if alias else nb
    names = ["f_i", "f_o"] + [
        f"{n}{'' if distinct == 1 else f'[{k}]'}" for k in range(nb) for n in ("f_c", "f_b")
    ]
    parts = []
    for a, n in zip(key, names):
        if a:
            parts.append(
                ("+" if a > 0 and parts else ("-" if a < 0 else ""))
                + (f"{abs(a)}" if abs(a) != 1 else "")
                + n
            )
    return "".join(parts) or "0"


# ------------------------------------------------------------------------------ the response


@eqx.filter_jit
def _spectral(sm: SpectralModel, waviness, check: bool, series_rtol):
    lin = sm.lin
    first = _response(lin, waviness)
    keys2, sources2, x2 = _second_order(sm, waviness, first)
    nbase = 2 + 2 * len(waviness)
    keys1 = _fold_keys(np.asarray(first.keys, int).reshape(-1, nbase), sm.alias)
    nu = jnp.asarray(keys2, float) @ lin.base_speeds()
    # Fold to one-sided lines, as the first order does; a 0 Hz line is real.
    x2 = jnp.where((nu < 0)[:, None, None], jnp.conj(x2), x2)
    x2 = jnp.where((nu == 0)[:, None, None], jnp.real(x2).astype(complex), x2)
    w = jnp.abs(nu)
    housing_q = None
    if lin.housing is not None:  # over rotor and housings, as the first order
        q2, u2, loads2 = housed_solve(lin, x2, w)
        housing_q = jnp.concatenate([first.housing_q, u2])
        x2_all = housed_forcing(lin.model.spindle, x2)
    else:
        h = jnp.linalg.inv(lin._dynamic_stiffness(w))
        q2 = jnp.einsum("nij,nj->ni", h, jnp.sum(x2, axis=1))
        loads2 = x2 - jnp.einsum("kij,nj->nki", lin.stiffness.astype(complex), q2)
        x2_all = jnp.sum(x2, axis=1)
    xt = x2_all[:, :5]
    res = LinearResponse(
        frequencies=jnp.concatenate([first.frequencies, w / (2 * jnp.pi)]),
        q=jnp.concatenate([first.q, q2]),
        loads=jnp.concatenate([first.loads, loads2]),
        forcing=jnp.concatenate([first.forcing, xt]),
        static_q=first.static_q,
        static_loads=first.static_loads,
        linearisation=lin,
        result=first.result,
        sources=first.sources + sources2,
        method="spectral",
        omits=OMITS_2,
        keys=tuple(map(tuple, keys1.tolist())) + tuple(map(tuple, np.asarray(keys2).tolist())),
        order=2,
        housing_q=housing_q,
    )
    code = first_failure(
        (~is_successful(first.result), first.result),
        (~is_successful(sm.terms.result), sm.terms.result),
    )
    if not check:
        return eqx.tree_at(lambda r: r.result, res, code)
    resid, cmin, ok = _check(lin, waviness, res, len(first.frequencies), x2_all)
    code = first_failure(
        (~is_successful(code), code),
        (~ok, RESULTS.ball_equilibrium_not_converged),
        (~(cmin > 0.0), RESULTS.contact_lost),
        (~jnp.isfinite(resid), RESULTS.nonfinite_value),
        (~(resid <= series_rtol), RESULTS.series_not_converged),
    )
    return eqx.tree_at(
        lambda r: (r.result, r.residual, r.min_contact_load),
        res,
        (code, resid, cmin),
        is_leaf=lambda x: x is None,
    )


def _check_instants(lin):
    """Instants spread over many turns of every base angle (a Kronecker sequence)."""
    wc = jnp.min(jnp.where(lin.cage_speed > 0, lin.cage_speed, 1.0))
    span = 40 * 2 * jnp.pi / wc
    g = np.mod(np.arange(1, CHECK_INSTANTS + 1) * 0.6180339887498949, 1.0)
    return span * jnp.asarray(g)


def _check(lin, waviness, res: LinearResponse, n1: int, x2):
    """The exact equations of motion on the engine's steady state at the check instants: the
    relative residual (third order over second order; `x2` the second-order forcing over all
    degrees of freedom) and the smallest contact load. With housings the residual is that of
    rotor and housings, their static forces those the time solve measures `u` from."""
    ts = _check_instants(lin)
    f = res.frequencies
    wv = 2 * jnp.pi * f
    rot = _cis(wv[None, :] * ts[:, None])  # (T, L)
    iw = jax.lax.complex(jnp.zeros_like(wv), wv)
    hq = None
    if res.housing_q is not None:
        hq = jnp.reshape(res.housing_q, (f.shape[0], -1))
    z = res.q if hq is None else jnp.concatenate([res.q, hq], axis=1)
    zt = jnp.real(jnp.einsum("tl,li->ti", rot, z))
    v = jnp.real(jnp.einsum("tl,li->ti", rot * iw, z))
    a = jnp.real(jnp.einsum("tl,li->ti", rot * iw * iw, z))
    moving2 = jnp.where(f[n1:] > 0, 1.0, 0.0).astype(complex)
    x2m = jnp.real(jnp.einsum("tl,li->ti", rot[:, n1:] * moving2, x2))
    model = lin.model
    h = 0 if hq is None else hq.shape[1] // 3

    def loads_at(t, zi):
        u = None if hq is None else jnp.reshape(zi[5:], (h, 3))
        ld, ok, cmin, fh = _housed_loads(model, t, res.static_q + zi[:5], u, waviness)
        return jnp.concatenate([jnp.sum(ld, axis=0), jnp.ravel(fh)]), ok, jnp.min(cmin)

    total, ok, cmin = jax.vmap(loads_at)(ts, zt)
    static_total = jnp.sum(res.static_loads, axis=0)
    if hq is None:
        m, c = lin.mass, lin.gyro + lin.damping
    else:  # the housings' springs are in their equation: k_h u - (f_h - f_h0)
        m, c = lin.housing.mass, lin.housing.damping
        _, k_h, _ = housing_arrays(model.spindle)
        static_total = jnp.concatenate([static_total, jnp.ravel(model.housing_preload)])
        total = total - jnp.concatenate([jnp.zeros(5), jnp.ravel(k_h)]) * zt
    r = a @ m.T + v @ c.T - (total - static_total)
    scale = jnp.sqrt(jnp.mean(jnp.sum(x2m**2, axis=-1)))
    resid = jnp.sqrt(jnp.mean(jnp.sum(r**2, axis=-1))) / jnp.maximum(scale, 1e-300)
    return resid, jnp.min(cmin), jnp.all(ok)


def spectral_response(
    model,
    waviness,
    *,
    order: int = 2,
    check: bool = True,
    series_rtol: float = SERIES_RTOL,
    q0=None,
    rtol: float = 1e-6,
    throw: bool = True,
) -> LinearResponse:
    """The rotor's steady-state response to waviness as lines: the spectral engine.

    **Arguments:**

    - `model`: a [`bearingjax.SpectralModel`][] from [`bearingjax.spectral_model`][] (reuse it
      across waviness samples), a [`bearingjax.LinearModel`][], [`bearingjax.RotorModel`][] or
      [`bearingjax.Spindle`][].
    - `waviness`: one [`bearingjax.Waviness`][] (or None) per bearing, as for
      [`bearingjax.simulate`][].
    - `order`: 1 (the first-order lines of Table 3: [`bearingjax.linear_response`][]) or 2 (also
      every sum, difference and harmonic line of second order: Tables 4-5, Table 3 `*2`).
    - `check`: evaluate the exact equations of motion on the result at `CHECK_INSTANTS` instants
      (`residual`, `min_contact_load`, the codes `series_not_converged` and `contact_lost`).
    - `series_rtol`: the largest `residual` accepted (the third-order force residual over the
      second-order forcing, RMS).
    - `q0`, `rtol`: as [`bearingjax.linearise`][]; `throw`: raise on a failure code (else read
      `.result`).

    **Returns:** a [`bearingjax.LinearResponse`][] with `method="spectral"`, `order=2`: the same
    channels, phases (`t = 0` where the time solve starts) and methods (`line_table`,
    `spectrum`, `signals`, `state_at` for a transient-free [`bearingjax.simulate`][]).

    `jit`/`vmap`/`grad`-able in the waviness and the model; one compilation per waviness
    structure (orders, ball counts).
    """
    check_float64()
    if order not in (1, 2):
        raise ValueError(f"order = {order!r} must be 1 or 2")
    if not series_rtol > 0:
        raise ValueError(f"series_rtol = {series_rtol!r} must be > 0")
    if order == 1:
        lin = model.lin if isinstance(model, SpectralModel) else model
        return linear_response(lin, waviness, q0=q0, rtol=rtol, throw=throw)
    if not isinstance(model, SpectralModel):
        model = spectral_model(model, q0=q0, rtol=rtol, throw=throw)
    nb = len(model.model.spindle.bearings)
    waviness = (None,) * nb if waviness is None else tuple(waviness)
    if len(waviness) != nb:
        raise ValueError(
            f"waviness: one entry (Waviness or None) per bearing ({nb}), got {len(waviness)}"
        )
    for k, (w, b) in enumerate(zip(waviness, model.model.spindle.bearings)):
        if w is not None and w.n_balls != b.n_balls:
            raise ValueError(f"waviness[{k}] is for {w.n_balls} balls; bearing {k} has {b.n_balls}")
    res = _spectral(model, waviness, check, jnp.asarray(series_rtol, float))
    if throw:
        detail = ""
        if res.residual is not None and not isinstance(res.residual, jax.core.Tracer):
            detail = f"(residual {float(res.residual):.3g}, series_rtol {series_rtol:g})"
        q = raise_if_failed(res.result, "spectral_response", res.q, detail)
        res = eqx.tree_at(lambda r: r.q, res, q)
    return res

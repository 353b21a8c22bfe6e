"""The frequency-domain first-order path: the rotor's response to small waviness, line by line,
without time stepping.

Where it applies. With an axial preload only, every ball of a bearing is in the same state at
the operating point, so for `Z >= 3` the linearised bearing stiffness seen by the rotor does not
depend on the cage angle. To first order in the waviness the rotor of Eq 23 is then a linear
time-invariant system,

    M q'' + (G + C) q' + K q = f(t),     f(t) = sum over lines of Re(F_line e^{i 2 pi f_line t}),

and each line's response follows from `H(w) = (K - w^2 M + i w (G + C))^-1`.

Where the forcing comes from (nothing re-typed). Ball `j` sits at `psi_j = omega_c t + phi_j`
(`phi_j = 2 pi (j-1)/Z`). The load it puts on the rotor at `q0` changes, to first order, by
`J(psi_j) dp_j(t)`, where `dp_j` are its seven [`bearingjax.internal.ContactPerturbation`][]
inputs (race waviness under it, its own waviness at both contacts, its oversize) and `J` is
the derivative of [`bearingjax.internal.bearing_loads_at`][] (the time solve's own load function:
the same ball equations, Eqs 10-22, azimuths and ball solve) with respect to them, taken by
forward-mode AD through the implicit ball equilibrium. Because the balls are alike, `J` of a
ball depends on its azimuth only through the rotation to the rotor frame,
`J(psi) = sum_{m=-1}^{1} A_m e^{i m psi}`; the `A_m` are the discrete Fourier transform of
the Jacobians of the `Z` balls at one instant (and the remainder of that transform is the check
that the balls *are* alike). Every perturbation is a sinusoid per ball,
`dp_j = Re(c_j e^{i w t})` (Eqs 1-6):

- race waviness `A cos(l theta + alpha)`: `w = l (omega_c - omega_r)`,
  `c_j = A e^{i (alpha + l phi_j)}`;
- ball waviness: `w = l omega_b`, `c_j = C_j e^{i gamma_j}` (times `(-1)^l` at the outer
  contact);
- oversize: `w = 0`, `c_j = h_j`.

Summing over the balls analytically gives lines at `m omega_c + w` with complex amplitudes
`sum_j A_m c_j e^{i m phi_j}`. For race waviness the ball sum keeps only `l + m = 0 (mod Z)`:
that selection *is* Table 3's rule (`l = iZ` axial, `l = iZ -+ 1` radial, `l = 1` at `f`).

What it omits, by construction: the harmonics (`*n`) of Table 3 and the sidebands of Tables 4-5
(products of waviness amplitudes), the cage-frequency line that ball waviness gives through the
balls' unequal mean sizes (second order), and any dependence of the lines on the amplitude. The
results say so: `method = "linear"` and `omits = OMITS`.

Times: `t = 0` is the instant the time solve starts (ball 1 at azimuth 0, race and ball angles
0), so the complex amplitudes carry the same phases as [`bearingjax.simulate`][]'s output.
"""

import dataclasses
from dataclasses import dataclass

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ._bearing import ContactPerturbation
from ._config import check_float64
from ._custom_types import Array
from ._dynamics import _housed_loads, bearing_loads_at
from ._frequencies import SpectralLine, race_label, race_lines
from ._housing import housed, housing_slots
from ._housing_linear import (
    HousingLinearisation,
    housed_response,
    housing_channels,
    linearise_housings,
)
from ._line_table import line_remainder, line_table
from ._model import RotorModel, prepare
from ._results import RESULTS, first_failure, raise_if_failed
from ._rotor import Spindle
from ._spectrum import Spectrum
from ._waviness import LINE_FAMILY, RACE_COMPONENTS, RACE_DIRECTION

OMITS = (
    "harmonics (Table 3 '*n') and sidebands (Tables 4-5), the second-order cage line of ball "
    "waviness, and every effect of second or higher order in the waviness amplitudes"
)
# ContactPerturbation fields, in order: the seven per-ball inputs differentiated.
PERTURBATIONS = tuple(f.name for f in dataclasses.fields(ContactPerturbation))
_Q_NAMES = ("x", "y", "z", "theta_x", "theta_y")
_LOAD_NAMES = ("Fx", "Fy", "Fz", "Mx", "My")


class LinearModel(eqx.Module):
    """A spindle linearised about a static displacement, for [`bearingjax.linear_response`][].

    Build with [`bearingjax.linearise`][] (one per operating point; reuse it for many waviness
    samples).

    - `model`: the [`bearingjax.RotorModel`][]; `q0`: the displacement linearised about (5,).
    - `static_loads`: `(bearings, 5)` loads on the rotor at `q0` without waviness.
    - `stiffness`: `(bearings, 5, 5)`, `K_k = -d(load of bearing k)/dq` at `q0` (AD).
    - `sensitivity`: `(bearings, 3, 5, 7)` complex: `A_m` (`m = -1, 0, 1`) of the load of one
      ball at azimuth `psi` per unit of each `PERTURBATIONS` input,
      `J(psi) = sum_m A_m e^{i m psi}`.
    - `mass`, `gyro`, `damping`: 5x5 `M`, `G`, `C` (`C` is the model's, e.g. the paper's
      numerical damping and any physical damping).
    - `cage_speed`, `spin_speed`: `(bearings,)` rad/s; `race_speeds`: `(inner, outer)` rad/s.
    - `variation`: the largest relative cage-angle dependence found (stiffness at two cage angles,
      and the balls' sensitivities against the `m = -1, 0, 1` form); `result`: a
      [`bearingjax.RESULTS`][] code (`linearisation_not_time_invariant` above `rtol`).
    """

    model: RotorModel
    q0: Array
    static_loads: Array
    stiffness: Array
    sensitivity: Array
    mass: Array
    gyro: Array
    damping: Array
    cage_speed: Array
    spin_speed: Array
    race_speeds: Array
    variation: Array
    result: RESULTS
    # Spindles with housing bodies: the system over rotor and housings (_housing_linear.py).
    housing: HousingLinearisation | None = None

    @property
    def n_balls(self) -> tuple:
        return tuple(b.n_balls for b in self.model.spindle.bearings)

    def base_speeds(self) -> Array:
        """`(omega_inner, omega_outer, omega_c[0], omega_b[0], omega_c[1], ...)` (rad/s): every
        line's angular frequency is an integer combination of these (`LinearResponse.keys`)."""
        cb = jnp.stack([self.cage_speed, self.spin_speed], axis=-1)
        return jnp.concatenate([self.race_speeds, jnp.reshape(cb, cb.shape[:-2] + (-1,))], -1)

    def frequency_response(self, frequency) -> Array:
        """`H = (K - w^2 M + i w (G + C))^-1` at `frequency` (Hz, any shape): complex, shape
        `(..., 5, 5)` (m/N, rad/(N m) ...); with housings `(..., n, n)` over `(q, u_1, ...)`."""
        w = 2 * jnp.pi * jnp.asarray(frequency, float)
        return jnp.linalg.inv(self._dynamic_stiffness(w))

    def _dynamic_stiffness(self, w):
        k = jnp.sum(self.stiffness, axis=0).astype(complex)
        c, m = (self.gyro + self.damping).astype(complex), self.mass.astype(complex)
        if self.housing is not None:  # over rotor and housings
            k, c = self.housing.stiffness.astype(complex), self.housing.damping.astype(complex)
            m = self.housing.mass.astype(complex)
        w = w.astype(complex)[..., None, None]
        return k - (w * w) * m + (1j * w) * c


def linearise(
    model: RotorModel | Spindle, q0=None, rtol: float = 1e-6, throw: bool = True
) -> LinearModel:
    """Linearise a prepared spindle about a static displacement for
    [`bearingjax.linear_response`][].

    **Arguments:**

    - `model`: [`bearingjax.RotorModel`][] from [`bearingjax.prepare`][] (a
      [`bearingjax.Spindle`][] is prepared with the defaults).
    - `q0`: static rotor displacement `(x, y, z, theta_x, theta_y)` (m, rad) to linearise about;
      default 0, the preloaded equilibrium of [`bearingjax.simulate`][].
    - `rtol`: largest relative dependence of the linearisation on the cage angle accepted.
    - `throw`: raise [`bearingjax.SolverError`][] if the linearisation is not time-invariant or
      a ball equilibrium failed (else read `.result`).

    **Returns:** [`bearingjax.LinearModel`][].

    **Raises:** [`bearingjax.SolverError`][] (`throw=True`) when the bearing stiffness depends
    on the cage angle (balls not all alike, e.g. a radial static displacement): the first-order
    frequency-domain path would give a wrong answer there; use [`bearingjax.simulate`][].
    """
    check_float64()
    if not isinstance(model, RotorModel):
        model = prepare(model)
    if model.spindle.loads:
        raise ValueError(
            "spindle.loads: the frequency-domain paths (linearise, spectral_model, "
            "linear_response, monte_carlo and identify with method 'linear' or 'spectral') do "
            "not take external loads yet (a radial load makes the linearisation vary with the "
            "cage angle; an unbalance adds a 1x line they lack); use simulate or method='time'"
        )
    q0 = jnp.zeros(5) if q0 is None else jnp.asarray(q0, float)
    if q0.shape != (5,):
        raise ValueError(f"q0 must have shape (5,) (x, y, z, theta_x, theta_y), got {q0.shape}")
    if not rtol > 0:
        raise ValueError(f"rtol = {rtol!r} must be > 0")
    lin = _linearise(model, q0, jnp.asarray(rtol, float))
    if throw:
        detail = ""
        if not isinstance(lin.variation, jax.core.Tracer):
            detail = (
                f"(relative dependence on the cage angle {float(lin.variation):.3g}, rtol {rtol:g})"
            )
        token = raise_if_failed(lin.result, "linearise", lin.sensitivity, detail)
        lin = eqx.tree_at(lambda m: m.sensitivity, lin, token)
    return lin


def _cis(x):
    """`e^{i x}` of a real array (no implicit float -> complex promotion)."""
    return jax.lax.complex(jnp.cos(x), jnp.sin(x))


class _GivenPerturbation(eqx.Module):
    """Stands in for a [`bearingjax.Waviness`][] in [`bearingjax.internal.bearing_loads_at`][]:
    the per-ball [`bearingjax.internal.ContactPerturbation`][] inputs, given directly (7, balls)."""

    inputs: Array

    def perturbation(self, cage_angles, inner_angle, outer_angle, spin_angle):
        return ContactPerturbation(*self.inputs)


@eqx.filter_jit
def _linearise(model: RotorModel, q0, rtol) -> LinearModel:
    sp = model.spindle
    zs = [b.n_balls for b in sp.bearings]
    zero = tuple(jnp.zeros((len(PERTURBATIONS), z)) for z in zs)

    def loads(q, pert, t):
        # The time solve's own load function (same ball solve, same azimuths).
        ld, ok = bearing_loads_at(model, t, q, tuple(_GivenPerturbation(p) for p in pert))
        return ld, (ld, ok)

    # One trace: the Jacobians in q and in the per-ball inputs at t = 0 (ball 1 at azimuth 0)
    # and when the cage has turned half a ball pitch (where a cage-angle dependence shows).
    wc = jnp.stack([bm.cage_speed for bm in model.bearings])
    t_half = jnp.min(jnp.asarray([np.pi / z for z in zs]) / wc)
    ts = jnp.stack([jnp.zeros(()), t_half])
    hl, full_variation = None, jnp.zeros(())
    if housed(sp):  # the Jacobians in the housings' u and of the ring forces too

        def loads_h(q, u, pert, t):
            ps = tuple(_GivenPerturbation(p) for p in pert)
            ld, ok, _, fh = _housed_loads(model, t, q, u, ps)
            return (ld, fh), ((ld, fh), ok)

        hl, kf, (jq, jac), (static, ok) = linearise_housings(model, q0, loads_h, zero, ts)
        full_variation = jnp.max(jnp.abs(kf[1] - kf[0])) / jnp.max(jnp.abs(kf[0]))
    else:
        (jq, jac), (static, ok) = jax.vmap(
            lambda t: jax.jacfwd(loads, argnums=(0, 1), has_aux=True)(q0, zero, t)
        )(ts)
    k0, k1 = -jq[0], -jq[1]  # (bearings, 5, 5)
    static, ok = static[0], jnp.all(ok)
    jac = [j[0] for j in jac]  # per bearing (bearings, 5, 7, Z), at t = 0
    sens, resid = [], []
    m = jnp.arange(-1, 2, dtype=float)
    for k, z in enumerate(zs):
        jk = jac[k][k]  # (5, 7, Z): bearing k's load per unit input of each of its balls
        phi = 2 * np.pi * np.arange(z) / z
        e = _cis(-m[:, None] * jnp.asarray(phi)[None, :])  # (3, Z)
        a = jnp.einsum("mj,icj->mic", e, jk.astype(complex)) / z  # (3, 5, 7)
        recon = jnp.real(jnp.einsum("mj,mic->icj", jnp.conj(e), a))
        resid.append(jnp.max(jnp.abs(recon - jk)) / jnp.maximum(jnp.max(jnp.abs(jk)), 1e-300))
        sens.append(a)
    kscale = jnp.maximum(jnp.max(jnp.abs(k0)), 1e-300)
    variation = jnp.maximum(jnp.max(jnp.abs(k1 - k0)) / kscale, jnp.max(jnp.stack(resid)))
    variation = jnp.maximum(variation, full_variation)
    sens = jnp.stack(sens)
    finite = jnp.all(jnp.isfinite(k0)) & jnp.all(jnp.isfinite(jnp.abs(sens)))
    result = first_failure(
        (~ok, RESULTS.ball_equilibrium_not_converged),
        (~finite, RESULTS.nonfinite_value),
        (~(variation <= rtol), RESULTS.linearisation_not_time_invariant),
    )
    wi, wo = sp.race_speeds
    return LinearModel(
        model=model,
        q0=q0,
        static_loads=static,
        stiffness=k0,
        sensitivity=sens,
        mass=sp.rotor.mass_matrix,
        gyro=model.gyro,
        damping=model.damping,
        cage_speed=jnp.stack([bm.cage_speed for bm in model.bearings]),
        spin_speed=jnp.stack([bm.spin_speed for bm in model.bearings]),
        race_speeds=jnp.stack([jnp.asarray(wi, float), jnp.asarray(wo, float)]),
        variation=variation,
        result=result,
        housing=hl,
    )


@dataclass(frozen=True)
class LineSpectrum(Spectrum):
    """A [`bearingjax.Spectrum`][] built from lines: each line's amplitude at its nearest bin
    (lines sharing a bin add as complex numbers). It has no leakage, no noise floor and none of
    the lines named in `omits`; `method` is `"linear"`; `lines` the `ChannelLine` list."""

    method: str = "linear"
    omits: str = OMITS
    lines: tuple = ()

    def amplitude_at(self, frequency: float, bins: int = 1) -> float:
        """Largest bin value within +-`bins` of `frequency` (each line sits on its nearest bin
        with its exact amplitude: nothing to interpolate)."""
        i = int(round(frequency / self.resolution))
        lo, hi = max(i - bins, 0), min(i + bins + 1, len(self.amplitudes))
        return float(np.max(self.amplitudes[lo:hi])) if hi > lo else 0.0

    def line_amplitude_at(self, frequency: float, tolerance: float = 1e-6) -> float:
        """Exact amplitude of the lines within `tolerance` (Hz) of `frequency` (0 if none)."""
        x = sum(
            (ln.amplitude for ln in self.lines if abs(ln.frequency - frequency) <= tolerance), 0j
        )
        return float(abs(x))


class LinearResponse(eqx.Module):
    """First-order response to waviness, as lines (SI; from [`bearingjax.linear_response`][]).

    Each channel is `static + sum_i Re(A_i e^{i 2 pi f_i t})`, `t` from the start of the time
    solve.

    - `frequencies`: `(lines,)` Hz (>= 0; several lines may share a frequency).
    - `q`: `(lines, 5)` complex amplitudes of `(x, y, z, theta_x, theta_y)`.
    - `loads`: `(lines, bearings, 5)` complex amplitudes of each bearing's
      `(F_x, F_y, F_z, M_x, M_y)` on the rotor: `F_line - K_k q_line` (as
      [`bearingjax.SimulationResult`][] `.loads`, the damping force is not part of them).
    - `forcing`: `(lines, 5)` the waviness load on the rotor held at `q0` (`F_line`).
    - `static_q`, `static_loads`: the displacement and loads without waviness.
    - `sources`: static per-line `(label, direction, source, harmonic, bearing, order, m)`.
    - `linearisation`: the [`bearingjax.LinearModel`][]; `result`: a [`bearingjax.RESULTS`][] code.
    - `method` = `"linear"`, `omits` = `OMITS` (what a time solve has and this has not).
    """

    frequencies: Array
    q: Array
    loads: Array
    forcing: Array
    static_q: Array
    static_loads: Array
    linearisation: LinearModel
    result: RESULTS
    sources: tuple = eqx.field(static=True)
    method: str = eqx.field(static=True, default="linear")
    omits: str = eqx.field(static=True, default=OMITS)
    # Static integer combination of `base_speeds(lin)` giving each line's angular frequency
    # (before the fold to >= 0): what the spectral engine multiplies lines by.
    keys: tuple = eqx.field(static=True, default=())
    order: int = eqx.field(static=True, default=1)
    # Spectral engine (order 2): relative equation residual and smallest contact load at the
    # check instants (None for order 1 or check=False).
    residual: Array | None = None
    min_contact_load: Array | None = None
    # Spindles with housings: `(lines, h, 3)` complex amplitudes of each housing's (x, y, z).
    housing_q: Array | None = None

    @property
    def model(self) -> RotorModel:
        return self.linearisation.model

    @property
    def success(self):
        return self.result == RESULTS.successful

    def channels(self) -> dict:
        """Complex line amplitudes per channel, `(lines,)` arrays, keyed as
        [`bearingjax.SimulationResult.channels`][] (`x` ... `theta_y`, `Fx[k]` ... `My[k]`; with
        housings `hx[k]`, `hvx[k]`, `hax[k]` ... of each housed bearing `k`)."""
        out = {n: self.q[..., i] for i, n in enumerate(_Q_NAMES)}
        for k in range(self.loads.shape[-2]):
            for i, n in enumerate(_LOAD_NAMES):
                out[f"{n}[{k}]"] = self.loads[..., k, i]
        if self.housing_q is not None:
            out.update(housing_channels(self))
        return out

    def _static(self) -> dict:
        out = {n: self.static_q[..., i] for i, n in enumerate(_Q_NAMES)}
        for k in range(self.static_loads.shape[-2]):
            for i, n in enumerate(_LOAD_NAMES):
                out[f"{n}[{k}]"] = self.static_loads[..., k, i]
        if self.housing_q is not None:  # u is measured from the housings' static position
            out.update(dict.fromkeys(housing_channels(self), jnp.zeros(self.static_q.shape[:-1])))
        return out

    def signals(self, ts) -> dict:
        """The channels as time signals at times `ts` (s, from the start of the time solve), static
        part included: what [`bearingjax.SimulationResult.channels`][] holds, to first order."""
        ts = jnp.asarray(ts, float)
        rot = _cis((2 * jnp.pi) * self.frequencies[..., None, :] * ts[..., :, None])
        stat = self._static()
        return {
            n: stat[n][..., None] + jnp.real(jnp.einsum("...tl,...l->...t", rot, a))
            for n, a in self.channels().items()
        }

    def state_at(self, t=0.0) -> Array:
        """`(q, q')` at time `t` (s), shape `(10,)` (SI; with housings `(q, u, q', u')`, `(10 + 6
        h,)`): e.g. `y0` for [`bearingjax.simulate`][], to start on the steady state."""
        rot = _cis((2 * jnp.pi) * self.frequencies * jnp.asarray(t, float))
        w = (2 * jnp.pi) * self.frequencies
        amps = self.q
        static = self.static_q
        if self.housing_q is not None:  # (q, u, q', u'), u about the housings' static position
            hq = self.housing_q
            amps = jnp.concatenate([amps, jnp.reshape(hq, hq.shape[:-2] + (-1,))], axis=-1)
            static = jnp.concatenate([static, jnp.zeros(amps.shape[-1] - 5)], axis=-1)
        q = static + jnp.real(jnp.einsum("...l,...li->...i", rot, amps))
        v = jnp.real(
            jnp.einsum("...l,...li->...i", rot * jax.lax.complex(jnp.zeros_like(w), w), amps)
        )
        return jnp.concatenate([q, v], axis=-1)

    def complex_amplitude_at(self, channel: str, frequency, tolerance: float = 1e-6):
        """Sum of the complex amplitudes of `channel`'s lines within `tolerance` (Hz) of
        `frequency` (jit-, vmap- and grad-friendly)."""
        a = self.channels()[channel]
        near = jnp.abs(self.frequencies - jnp.asarray(frequency, float)[..., None]) <= tolerance
        return jnp.sum(jnp.where(near, a, jnp.zeros((), complex)), axis=-1)

    def amplitude_at(self, channel: str, frequency, tolerance: float = 1e-6):
        """`|complex_amplitude_at(...)|`: the line's amplitude as a spectrum reads it."""
        return jnp.abs(self.complex_amplitude_at(channel, frequency, tolerance))

    def line_table(
        self,
        channel: str,
        threshold: float = 1e-9,
        tolerance: float = 1e-6,
        include_static: bool = False,
    ) -> list:
        """The lines of one channel as [`bearingjax.ChannelLine`][] (strongest first), lines at
        the same frequency (within `tolerance` Hz) merged as complex numbers, those below
        `threshold` times the strongest dropped (what they add up to:
        [`bearingjax.LinearResponse.remainder`][]); the 0 Hz line only with `include_static`
        (outside `jit`)."""
        return line_table(self, channel, threshold, tolerance, include_static)

    def remainder(self, channel: str, threshold: float = 1e-3, tolerance: float = 1e-6):
        """What `line_table(channel, threshold)` leaves out: a [`bearingjax.LineRemainder`][]
        (the count of lines below, the sum of their amplitudes, a bound on their sum's peak,
        and their RMS)."""
        return line_remainder(self, channel, threshold, tolerance)

    def _spectral_line(self, i) -> SpectralLine:
        label, direction, source, harmonic, bearing, order, m = self.sources[i]
        return SpectralLine(
            float(self.frequencies[i]),
            label,
            direction,
            f"bearing {bearing}: {source}",
            harmonic,
            0,
        )

    def spectrum(
        self,
        channel: str,
        duration: float,
        sample_rate: float,
        name: str | None = None,
        unit: str = "",
        remove_mean: bool = True,
        threshold: float = 0.0,
    ) -> LineSpectrum:
        """A [`bearingjax.LineSpectrum`][] of one channel on the grid of a record of `duration` (s)
        sampled at `sample_rate` (Hz), the grid [`bearingjax.amplitude_spectrum`][] gives such a
        record: resolution `1/duration`, bins up to `sample_rate/2`. Each line lands on its nearest
        bin (lines in one bin add as complex numbers); with `remove_mean` the 0 Hz bin is 0, as
        `amplitude_spectrum(remove_mean=True)` makes it. Lines above the Nyquist frequency are
        dropped (a sampled record would alias them)."""
        n = int(round(duration * sample_rate))
        if n < 4:
            raise ValueError(f"duration x sample_rate = {n} samples; need at least 4")
        dt = 1.0 / sample_rate
        freqs = np.fft.rfftfreq(n, dt)
        res = 1.0 / (n * dt)
        lines = self.line_table(channel, threshold=threshold, include_static=not remove_mean)
        amps = np.zeros(freqs.size, complex)
        if not remove_mean:
            amps[0] += complex(np.asarray(self._static()[channel]))
        for ln in lines:
            i = int(round(ln.frequency / res))
            if i < freqs.size:
                amps[i] += ln.amplitude
        return LineSpectrum(
            frequencies=freqs,
            amplitudes=np.abs(amps),
            resolution=res,
            window="lines",
            name=channel if name is None else name,
            unit=unit,
            lines=tuple(lines),
            complex_amplitudes=amps,
            n_samples=n,
        )

    def spectral_lines(self) -> list:
        """Every line (all channels) as a [`bearingjax.SpectralLine`][], once per source and
        frequency."""
        seen, out = set(), []
        for i in range(len(self.sources)):
            ln = self._spectral_line(i)
            key = (round(ln.frequency, 6), ln.source, ln.label)
            if key not in seen:
                seen.add(key)
                out.append(ln)
        return out


def linear_response(
    model, waviness, *, q0=None, rtol: float = 1e-6, throw: bool = True
) -> LinearResponse:
    """First-order (small-waviness) response of the rotor, line by line in the frequency domain.

    The linear time-invariant counterpart of [`bearingjax.simulate`][]: the same channels and
    phases (`t = 0` where the time solve starts), no time stepping, no transient. Each waviness
    component's forcing at each of its lines is the derivative of the ball equations (Eqs 10-22)
    with respect to the per-ball perturbation, summed analytically over the balls (module
    docstring); lines of different components at one frequency add as complex numbers.

    **Arguments:**

    - `model`: a [`bearingjax.LinearModel`][] from [`bearingjax.linearise`][] (reuse it across
      waviness samples), or a [`bearingjax.RotorModel`][] / [`bearingjax.Spindle`][] (linearised
      here).
    - `waviness`: tuple with one [`bearingjax.Waviness`][] (or None) per bearing, as for
      [`bearingjax.simulate`][].
    - `q0`, `rtol`: as [`bearingjax.linearise`][] (used when `model` is not yet a
      [`bearingjax.LinearModel`][]).
    - `throw`: raise if the linearisation is not applicable (else read `.result`).

    **Returns:** [`bearingjax.LinearResponse`][] (`method="linear"`, `omits=OMITS`: it has none of
    the harmonics and sidebands of Tables 3 `*n`, 4 and 5, which are of higher order in the
    waviness).

    `jit`/`vmap`/`grad`-able in the waviness amplitudes and phases (and the model); one
    compilation per waviness structure (orders, ball count).
    """
    check_float64()
    if not isinstance(model, LinearModel):
        model = linearise(model, q0=q0, rtol=rtol, throw=throw)
    nb = len(model.model.spindle.bearings)
    if waviness is None:
        waviness = (None,) * nb
    waviness = tuple(waviness)
    if len(waviness) != nb:
        raise ValueError(
            f"waviness: one entry (Waviness or None) per bearing ({nb}), got {len(waviness)}"
        )
    for k, (w, z) in enumerate(zip(waviness, model.n_balls)):
        if w is not None and w.n_balls != z:
            raise ValueError(f"waviness[{k}] is for {w.n_balls} balls; bearing {k} has {z}")
    res = _response(model, waviness)
    if throw:
        q = raise_if_failed(
            res.result, "linear_response", res.q, "The linearisation does not apply; use simulate."
        )
        res = eqx.tree_at(lambda r: r.q, res, q)
    return res


@eqx.filter_jit
def _response(lin: LinearModel, waviness) -> LinearResponse:
    sp = lin.model.spindle
    nb = len(sp.bearings)
    wi, wo = lin.race_speeds[0], lin.race_speeds[1]
    nus, xs, bearing_of, sources, keys = [], [], [], [], []
    nbase = 2 + 2 * nb
    # With housings each line's forcing is on the rotor (5) and on its bearing's ring (3).
    slots = housing_slots(sp) if lin.housing is not None else None
    width = 5 if slots is None else 8

    def key(k, m=0, race=None, order=0, spin=0):
        v = np.zeros(nbase, int)
        v[2 + 2 * k] += m
        if race is not None:  # l (omega_c - omega_r)
            v[2 + 2 * k] += order
            v[race] -= order
        v[3 + 2 * k] += spin
        return tuple(int(x) for x in v)

    for k, w in enumerate(waviness):
        if w is None:
            continue
        z = sp.bearings[k].n_balls
        a = lin.sensitivity[k]  # (3, 5, 7): A_m, m = -1, 0, 1
        if slots is not None:  # (3, 8, 7): and on the ring (zero where it is fixed)
            ring = lin.housing.ring_sensitivity[slots[k]] if k in slots else jnp.zeros((3, 3, 7))
            a = jnp.concatenate([a, ring.astype(a.dtype)], axis=1)
        wc, wb = lin.cage_speed[k], lin.spin_speed[k]
        phi = jnp.asarray(2 * np.pi * np.arange(z) / z)
        for ch, name in enumerate(RACE_COMPONENTS):  # input ch of ContactPerturbation
            comp, kind, race = LINE_FAMILY[name], RACE_DIRECTION[name], getattr(w, name)
            wr = wi if comp == "inner" else wo
            sel = race_lines(z, race.orders)
            if not sel:
                continue
            idx = np.array([s[0] for s in sel])
            ls = np.array([s[1] for s in sel], float)
            ms = np.array([s[2] for s in sel])
            coef = race.amplitudes[idx].astype(complex) * _cis(race.phases[idx])  # A e^{i alpha}
            # sum_j e^{i (l + m) phi_j} = Z on the selected lines.
            xs.append(z * a[ms + 1, :, ch] * coef[:, None])
            nus.append(jnp.asarray(ms, float) * wc + jnp.asarray(ls) * (wc - wr))
            for _, order, m in sel:
                lab, harm = race_label(comp, order, m, z)
                src = f"{comp} l={order}" + (" (axial waviness)" if kind == "axial" else "")
                sources.append((lab, "axial" if m == 0 else "radial", src, harm, k, order, m))
                keys.append(key(k, m, 0 if comp == "inner" else 1, order))
                bearing_of.append(k)
        bw = w.balls
        if bw.orders:
            e = _cis(jnp.arange(-1, 2, dtype=float)[:, None] * phi[None, :])  # (3, Z)
            c = bw.amplitudes.astype(complex) * _cis(bw.phases)  # (Z, n): C_j e^{i gamma_j}
            s = e @ c  # (3, n): sum_j c_j e^{i m phi_j}
            sign = jnp.asarray([(-1.0) ** o for o in bw.orders], complex)  # outer: (-1)^l
            x = (
                a[:, None, :, 4] * s[:, :, None] + a[:, None, :, 5] * (s * sign)[:, :, None]
            )  # (3, n, 5)
            xs.append(jnp.reshape(x, (-1, width)))
            ls = jnp.asarray(bw.orders, float)
            nus.append(jnp.reshape(jnp.arange(-1, 2, dtype=float)[:, None] * wc + ls * wb, (-1,)))
            for m in (-1, 0, 1):
                for o in bw.orders:
                    direction = "axial" if m == 0 else "radial"
                    sources.append(("B", direction, f"ball l={o}", 1, k, o, m))
                    keys.append(key(k, m, spin=o))
                    bearing_of.append(k)
        # Oversize: constant per ball. m = -1 is the conjugate partner of m = +1 (h real), so
        # the line at f_c gets 2 A_1 sum h_j e^{i phi_j}; m = 0 is a static load.
        h = w.oversize.astype(complex)
        s0, s1 = jnp.sum(h), jnp.sum(h * _cis(phi))
        xs.append(jnp.stack([a[1, :, 6] * s0, 2 * a[2, :, 6] * s1]))
        nus.append(jnp.stack([0.0 * wc, wc]))
        sources.append(("static", "axial", "oversize", 0, k, 1, 0))
        sources.append(("C", "radial", "oversize", 1, k, 1, 1))
        keys += [key(k), key(k, 1)]
        bearing_of += [k, k]
    if xs:
        x = jnp.concatenate(xs, axis=0)
        nu = jnp.concatenate(nus)
    else:
        x, nu = jnp.zeros((0, width), complex), jnp.zeros(0)
    # Fold to one-sided lines: Re(X e^{i nu t}) = Re(conj(X) e^{i |nu| t}); a 0 Hz line is real.
    x = jnp.where((nu < 0)[:, None], jnp.conj(x), x)
    x = jnp.where((nu == 0)[:, None], jnp.real(x).astype(complex), x)
    w = jnp.abs(nu)
    housing_q = None
    if slots is not None:
        q, housing_q, loads = housed_response(lin, x, w, bearing_of)
        x = x[:, :5]
    else:
        # H depends on the model only: under vmap over waviness samples it is computed once.
        h = jnp.linalg.inv(lin._dynamic_stiffness(w))
        q = jnp.einsum("nij,nj->ni", h, x)
        onehot = np.eye(nb)[np.asarray(bearing_of, int)] if bearing_of else np.zeros((0, nb))
        onehot = jnp.asarray(onehot)
        loads = onehot[:, :, None].astype(complex) * x[:, None, :] - jnp.einsum(
            "kij,nj->nki", lin.stiffness.astype(complex), q
        )
    # Static part: the loads at q0 (the preload) and q0 itself.
    return LinearResponse(
        frequencies=w / (2 * jnp.pi),
        q=q,
        loads=loads,
        forcing=x,
        static_q=lin.q0,
        static_loads=lin.static_loads,
        linearisation=lin,
        result=lin.result,
        sources=tuple(sources),
        keys=tuple(keys),
        housing_q=housing_q,
    )

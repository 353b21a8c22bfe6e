"""Nuisance parameters of an identification: the shaft speed and each channel's gain.

A record from a real test comes with a shaft speed known to about 1 % and sensor gains known to
5-10 %. Both can be fitted beside the waviness ([`bearingjax.Nuisance`][]), each with a Gaussian
prior on its logarithm whose width is what the user knows (the relative standard deviation). The
prior enters the misfit as one more residual, `(log value - log prior mean) / sigma`, so that
the fit is the maximum a posteriori estimate and the standard errors of the waviness include
what the nuisances leave uncertain.

**Speed.** Every line's frequency is an integer combination of the base speeds (races, cages,
ball spins), and these are proportional to the shaft speed at a fixed operating point; so is the
gyroscopic matrix. Inside the fit the speed acts through that kinematic scaling of the
linearisation ([`scale_speed`][bearingjax._identify.nuisance.scale_speed]): the lines'
frequencies and the rotor's frequency response at them follow the speed exactly; the operating
point (contact angles, stiffness, ball sensitivities, which the centrifugal and gyroscopic loads
move) stays that of the model's speed. That remainder is of first order in the speed's change,
and the change is kept small: a speed 1 % off moves a 5 kHz line by 50 Hz, several bins of a
50 ms record, out of the reach of any gradient, so before the fit a **search** over the speed
(trials spaced so that no line moves by more than a quarter bin, over +-`search` prior standard
deviations) takes the speed at which the model's magnitude spectrum at the start agrees best with
the measured one (the cosine similarity of the magnitudes above the lowest bins, summed over
the channels). The model is then prepared at the speed found (its exact operating point) and the
fit refines the speed from there by a fraction of a bin, under the prior centred on the nominal
speed. The search and the scaling need the frequency-domain forward models (`method="spectral"`
or `"linear"`); the time solve's final check runs at the fitted speed.

**Damping.** A factor on the model's damping matrix (modal damping is the least known part of
a rotor model, and the lines near a mode follow it). It moves no operating point, so scaling the
linearisation's damping is exact, for the first-order lines and the second-order ones alike.

**Preload.** A factor on the spindle's preload moves the operating point (contact angles and
stiffness, the cage speed): the fit moves through the linearisation interpolated in the
preload's logarithm (the first-order model at the model's preload and at 5 % more,
[`preload_slope`][bearingjax._identify.nuisance.preload_slope]; the spectral engine's second
derivatives held), and where the fitted preload is more than 0.1 % from the model's, the model
is prepared again there and the fit repeated from its values (the interpolation then spans
a fraction of a percent; `fit.nuisance["preload"]["passes"]`).

**Gains.** The model's spectrum of a channel is multiplied by its gain. Where one channel alone
informs an unknown, the unknown's amplitude and that channel's gain act on the data as one
product: the prior is what separates them, and the amplitude's standard error then holds the
gain's uncertainty (the relative error of the amplitude cannot fall below the gain's prior).
"""

from dataclasses import dataclass, replace

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._linear import LinearModel, linear_response, linearise
from .._model import RotorModel, prepare
from .._spectral import SERIES_RTOL, SpectralModel, _spectral
from .measured import _spectrum_jnp

# The search's trials move the highest line of the spectrum by at most this many bins each.
SEARCH_STEP_BINS = 0.25
_KINDS = ("speed", "gain")


@dataclass(frozen=True)
class NuisanceParameter:
    """One nuisance parameter of the fit: `kind` `"speed"` (the shaft speed's factor on the
    model's), `"damping"` (a factor on the damping matrix) or `"gain"` (of `channel`). Fitted as
    a logarithm, as amplitudes are."""

    kind: str
    channel: str | None = None

    @property
    def name(self) -> str:
        if self.kind == "gain":
            return f"gain of {self.channel}"
        return f"{self.kind} factor" if self.kind != "speed" else "shaft speed factor"


@dataclass(frozen=True)
class Nuisance:
    """What [`bearingjax.identify`][] fits beside the unknowns, and what is known of it.

    - `speed`: relative standard deviation of the shaft speed about the model's (e.g. `0.01`:
      known to 1 %), or None (held at the model's). Needs `method="spectral"` or `"linear"`.
    - `damping`: relative standard deviation of a factor on the model's damping matrix (e.g.
      `0.5`: modal damping known to about 50 %), or None (held).
    - `preload`: relative standard deviation of a factor on the spindle's preload (e.g. `0.2`),
      or None (held).
    - `gains`: relative standard deviation of every channel's gain about 1 (e.g. `0.1`), or a
      `{channel: sigma}` dict (channels not named are held), or None (all held).
    - `search`: half-width of the speed search, in prior standard deviations (0: no search,
      the fit starts at the model's speed; use only where it is known to a fraction of a bin).

    The results are in `IdentificationResult.nuisance`.
    """

    speed: float | None = None
    gains: float | dict | None = None
    search: float = 3.0
    damping: float | None = None
    preload: float | None = None

    def __post_init__(self):
        if self.speed is not None:
            _sigma("speed", self.speed, 0.2)
        if self.damping is not None:
            _sigma("damping", self.damping, 2.0)
        if self.preload is not None:
            _sigma("preload", self.preload, 1.0)
        if isinstance(self.gains, dict):
            for k, v in self.gains.items():
                _sigma(f"gains[{k!r}]", v, 1.0)
        elif self.gains is not None:
            _sigma("gains", self.gains, 1.0)
        s = float(self.search)
        if not np.isfinite(s) or not 0 <= s <= 10:
            raise ValueError(f"Nuisance search = {self.search!r}: give 0 to 10 standard deviations")

    def parameters(self, channels) -> tuple:
        """The fitted nuisance parameters and their prior sigmas (of the logarithm)."""
        out, sig = [], []
        if self.speed is not None:
            out.append(NuisanceParameter("speed"))
            sig.append(float(self.speed))
        if self.damping is not None:
            out.append(NuisanceParameter("damping"))
            sig.append(float(self.damping))
        if self.preload is not None:
            out.append(NuisanceParameter("preload"))
            sig.append(float(self.preload))
        gains = self.gains
        if gains is not None:
            if isinstance(gains, dict):
                bad = [k for k in gains if k not in channels]
                if bad:
                    raise ValueError(
                        f"Nuisance gains: {bad} are not measured channels ({list(channels)})"
                    )
            for k in channels:
                g = gains.get(k) if isinstance(gains, dict) else gains
                if g is not None:
                    out.append(NuisanceParameter("gain", k))
                    sig.append(float(g))
        return tuple(out), np.array(sig, float)


def _sigma(name, v, most):
    x = float(v) if isinstance(v, (int, float, np.floating)) and not isinstance(v, bool) else None
    if x is None or not np.isfinite(x) or not 0 < x <= most:
        raise ValueError(
            f"Nuisance {name} = {v!r}: give the relative standard deviation, in (0, {most:g}] "
            "(e.g. 0.01 for 1 %)"
        )


def nuisance_values(params, values) -> dict:
    """`{"speed": factor, "damping": factor, "preload": factor, "gains": {channel: gain}}`
    from the physical values of `params` (those that are `NuisanceParameter`s; other entries
    are skipped; a nuisance not fitted is absent)."""
    out = {"gains": {}}
    for i, u in enumerate(params):
        if isinstance(u, NuisanceParameter):
            if u.kind == "gain":
                out["gains"][u.channel] = values[i]
            else:
                out[u.kind] = values[i]
    return out


# The fields of a LinearModel that move with the preload (the operating point's), interpolated
# in the preload's logarithm by `with_preload`.
_PRELOAD_FIELDS = ("q0", "static_loads", "stiffness", "sensitivity", "damping", "cage_speed",
                   "spin_speed")  # fmt: skip
PRELOAD_STEP = 0.05


def preload_slope(lin, model: RotorModel) -> tuple:
    """`d(field)/d ln(preload)` of the first-order linearisation's operating-point fields, by a
    difference over a preload `1 + PRELOAD_STEP` times higher (one more operating point)."""
    first = lin.lin if isinstance(lin, SpectralModel) else lin
    _, up = relinearised(first, model, 1.0, 1.0 + PRELOAD_STEP)
    h = np.log1p(PRELOAD_STEP)
    diff = (getattr(up, f) - getattr(first, f) for f in _PRELOAD_FIELDS)
    return tuple(d * jnp.asarray(1.0 / h, d.dtype) for d in diff)


def with_preload(model, factor, slope):
    """The linearisation moved to `factor` times its preload along `slope` (`preload_slope`)."""
    if isinstance(model, SpectralModel):
        return eqx.tree_at(lambda m: m.lin, model, with_preload(model.lin, factor, slope))
    x = jnp.log(factor)
    return eqx.tree_at(
        lambda m: tuple(getattr(m, f) for f in _PRELOAD_FIELDS),
        model,
        tuple(getattr(model, f) + x.astype(d.dtype) * d for f, d in zip(_PRELOAD_FIELDS, slope)),
    )


def scale_damping(model, factor):
    """A linearisation ([`bearingjax.LinearModel`][], [`bearingjax.SpectralModel`][]) or a
    [`bearingjax.RotorModel`][] with its damping matrix times `factor`."""
    if isinstance(model, SpectralModel):
        return eqx.tree_at(lambda m: m.lin, model, scale_damping(model.lin, factor))
    return eqx.tree_at(lambda m: m.damping, model, model.damping * factor)


def scale_speed(model, factor, exponents=None):
    """The linearisation (a [`bearingjax.LinearModel`][] or [`bearingjax.SpectralModel`][]) with
    the race speeds and the gyroscopic matrix scaled by `factor`, and each bearing's cage and
    ball spin speeds by `factor ** exponent` (the kinematic part of a change of shaft speed;
    the operating point is kept). `exponents`: `(cage, spin)`, `d ln(omega) / d ln(Omega)` per
    bearing ([`speed_exponents`][bearingjax._identify.nuisance.speed_exponents]: the
    centrifugal and gyroscopic loads move the contact angles, so the cage and spin speeds are
    not quite proportional to the shaft speed; 1.117 for the cage of a 15-ball pair at
    20000 rpm); None: 1."""
    if isinstance(model, SpectralModel):
        return eqx.tree_at(lambda m: m.lin, model, scale_speed(model.lin, factor, exponents))
    lin = model
    ec, eb = (1.0, 1.0) if exponents is None else exponents
    return eqx.tree_at(
        lambda m: (m.cage_speed, m.spin_speed, m.race_speeds, m.gyro),
        lin,
        (lin.cage_speed * factor**ec, lin.spin_speed * factor**eb, lin.race_speeds * factor,
         lin.gyro * factor),
    )  # fmt: skip


def speed_exponents(lin, model, step=1e-3) -> tuple:
    """`(cage, spin)`: `d ln(omega) / d ln(Omega)` of each bearing's cage and ball spin speeds
    at `model`'s operating point (`lin` its linearisation), by a difference over a speed
    `1 + step` times higher (one more operating point, tens of ms)."""
    first = lin.lin if isinstance(lin, SpectralModel) else lin
    _, up = relinearised(first, model, 1.0 + step)

    def e(a, b):
        a, b = np.asarray(a), np.asarray(b)
        ok = (a > 0) & (b > 0)
        return jnp.asarray(np.where(ok, np.log(np.where(ok, b / np.where(ok, a, 1), 1.0))
                                    / np.log1p(step), 1.0))  # fmt: skip

    return e(first.cage_speed, up.cage_speed), e(first.spin_speed, up.spin_speed)


def response(lin, waviness):
    """The lines of `waviness` by the first-order path or the spectral engine (no checks)."""
    if isinstance(lin, LinearModel):
        return linear_response(lin, waviness, throw=False)
    return _spectral(lin, waviness, False, jnp.asarray(SERIES_RTOL, float))


def model_at_speed(model: RotorModel, factor: float, preload: float = 1.0) -> RotorModel:
    """`model` prepared again at `factor` times its speed (and `preload` times its preload):
    the same numerical and extra damping (the damping matrix is the structure's; the numerical
    part `c diag(K)` follows `K`)."""
    c = model.numerical_damping
    extra = model.damping - jnp.diag(jnp.concatenate([c * jnp.diag(model.stiffness)[:3],
                                                      jnp.zeros(2)]))  # fmt: skip
    # arrays, never Python floats (a float leaf is static to jit: one compile per value)
    sp = eqx.tree_at(lambda s: (s.speed, s.preload), model.spindle,
                     (jnp.asarray(model.spindle.speed * float(factor), float),
                      jnp.asarray(model.spindle.preload * float(preload), float)))  # fmt: skip
    return prepare(sp, numerical_damping=c, damping=extra, newton_steps=model.newton_steps,
                   layout=model.layout)  # fmt: skip


def relinearised(lin, model: RotorModel, factor: float, preload: float = 1.0):
    """`(model, linearisation)` at `factor` times `model`'s speed: the operating point and the
    first-order linearisation exact there (cheap: tens of ms); a spectral engine keeps its
    second derivatives from `lin` (seconds to recompute; they move the second-order lines by
    about a quarter of the speed's relative change)."""
    m = model_at_speed(model, factor, preload)
    new = linearise(m)
    if isinstance(lin, SpectralModel):
        return m, SpectralModel(new, lin.terms, lin.alias)
    return m, new


def scaling_error(pb, model, factor, waviness) -> float:
    """The kinematic scaling's own error at the fitted speed: the largest change of a
    first-order line between `pb.linear` scaled by `factor` and the linearisation prepared at
    that speed, over its channel's strongest line (channels whose lines all stand under their
    noise sigma do not count: there the difference cannot matter)."""
    lin = pb.linear
    first = lin.lin if isinstance(lin, SpectralModel) else lin
    _, exact = relinearised(first, model, factor)
    a = linear_response(scale_speed(first, factor, pb.speed_exponents), waviness, throw=False)
    a = a.channels()
    b = linear_response(exact, waviness, throw=False).channels()
    worst = 0.0
    for c, k in enumerate(pb.names):
        x, y = np.abs(np.asarray(a[k])), np.abs(np.asarray(b[k]))
        top = np.max(y) if y.size else 0.0
        if top > np.median(np.asarray(pb.sigma[c])):
            worst = max(worst, float(np.max(np.abs(x - y)) / top))
    return worst


class _Search(eqx.Module):
    lin: object
    waviness: tuple
    measured: tuple  # magnitudes per channel, the lowest bins zeroed
    names: tuple = eqx.field(static=True)
    n: int = eqx.field(static=True)
    n_bins: int = eqx.field(static=True)
    rate: float = eqx.field(static=True)
    transient: float = eqx.field(static=True)


@eqx.filter_jit
def _scores(sp: _Search, factors):
    ts = sp.transient + jnp.arange(sp.n, dtype=float) / sp.rate

    def one(s):
        ch = response(scale_speed(sp.lin, s), sp.waviness).signals(ts)
        tot = 0.0
        for k, m in zip(sp.names, sp.measured):
            a = jnp.abs(_spectrum_jnp(ch[k])[: sp.n_bins]) * (m > 0).astype(float)
            tot = tot + jnp.sum(a * m) / jnp.sqrt(jnp.sum(a * a) * jnp.sum(m * m) + 1e-300)
        return tot

    return jax.lax.map(one, factors)


def search_speed(lin, waviness, measured, n, rate, transient, sigma, width, low_bins,
                 excluded=None):  # fmt: skip
    """The speed factor (on `lin`'s) at which the model's magnitude spectrum agrees best with
    the measured one, over `1 +- width sigma`; and the table of `(factors, scores)`. The bins
    `excluded` (a mask: the declared lines the model lacks) count on neither side."""
    f = np.asarray(measured.frequencies)
    df = f[1] - f[0]
    names = tuple(measured.channels)
    mags = []
    for k in names:
        m = np.abs(np.asarray(measured.channels[k]))
        m[: int(np.ceil(low_bins))] = 0.0
        if excluded is not None:
            m[np.asarray(excluded, bool)] = 0.0
        mags.append(jnp.asarray(m))
    resp = response(lin, waviness)
    fr = np.asarray(resp.frequencies)
    inside = fr[(fr > low_bins * df) & (fr < f[-1])]
    top = float(np.max(inside)) if inside.size else float(f[-1])
    half = float(width) * float(sigma)
    step = SEARCH_STEP_BINS * df / top
    k = int(np.ceil(half / step))
    factors = np.exp(np.linspace(-half, half, 2 * k + 1))
    sp = _Search(lin, tuple(waviness), tuple(mags), names, int(n), len(f), float(rate),
                 float(transient))  # fmt: skip
    scores = np.asarray(_scores(sp, jnp.asarray(factors)))
    i = int(np.argmax(scores))
    best = factors[i]
    if 0 < i < len(factors) - 1:  # parabola through the best trial and its neighbours
        y0, y1, y2 = scores[i - 1], scores[i], scores[i + 1]
        den = y0 - 2 * y1 + y2
        if den < 0:
            best = float(
                np.exp(
                    np.log(best) + 0.5 * (y0 - y2) / den * (np.log(factors[1]) - np.log(factors[0]))
                )
            )
    return float(best), (factors, scores)


def check_nuisance(nuisance, method, misfit, auto):
    """Refuse a nuisance the chosen method or misfit cannot fit, before anything runs."""
    if nuisance is None:
        return
    if not isinstance(nuisance, Nuisance):
        raise ValueError(f"nuisance must be a bearingjax.Nuisance, got {type(nuisance).__name__}")
    for name in ("speed", "preload"):
        if getattr(nuisance, name) is not None and method == "time":
            raise ValueError(
                f"nuisance {name} needs method='spectral' or 'linear' (the fit moves the lines "
                "through the linearisation); the final check runs the time solve at the fitted "
                f"{name}"
            )
    if not auto and misfit != "likelihood":
        raise ValueError(
            f"nuisance: the nuisances' priors need misfit='likelihood', got misfit={misfit!r}"
        )


def speed_search(model, measured, start, nuisance, method, sample_rate, transient, progress,
                 exclude=None):  # fmt: skip
    """`(model, linearisation, factor, exponents, trials)`: the model prepared at the speed the
    search finds (its factor on the given model's speed), its `speed_exponents` and the
    search's `(factors, scores)`; or the given model where no speed is fitted. The declared
    exclusions (`exclude`, widened for strong lines as the noise floor's are) are left out of
    the search; detection is not used there, since at a wrong speed the model's own lines may
    lie away from where it predicts them."""
    if nuisance is None or nuisance.speed is None:
        return model, None, 1.0, None, None
    if not float(model.speed) > 0:
        raise ValueError("nuisance speed: the model's speed is 0 rpm; give its nominal speed")
    from .misfit import MIN_LINE_BINS, _linearised  # (misfit imports this module)

    lin0 = _linearised(model, method)
    if nuisance.search == 0:
        return model, lin0, 1.0, speed_exponents(lin0, model), None
    rate, n = measured.record(sample_rate)
    excluded = None
    from .noise import Exclusions, _near, estimate_noise

    if isinstance(exclude, Exclusions):  # (anything else is refused by name after the search)
        try:
            excluded = estimate_noise(measured, model, start, replace(exclude, detect=False),
                                      low_bins=MIN_LINE_BINS).excluded  # fmt: skip
        except ValueError:  # no floor to widen the bands by: the declared bands as given
            excluded = _near(np.asarray(measured.frequencies), exclude.declared(model),
                             exclude.width_bins * measured.resolution)  # fmt: skip
    factor, (trials, scores) = search_speed(lin0, start, measured, n, rate, transient,
                                            nuisance.speed, nuisance.search, MIN_LINE_BINS,
                                            excluded)  # fmt: skip
    m, lin = relinearised(lin0, model, factor)
    if progress:
        print(f"  identify: speed search over {len(trials)} trials within +-"
              f"{nuisance.search * nuisance.speed:.2%}: factor {factor:.5f} "
              f"({float(m.speed) * 30 / np.pi:.1f} rpm); the model is prepared there",
              flush=True)  # fmt: skip
    return m, lin, factor, speed_exponents(lin, m), (trials, scores)


def split_nuisance(out, params, sig, k, searched, nominal) -> dict:
    """Take the nuisances' columns out of the fit's fields (`out`, in place) into a dict per
    nuisance: the speed as its factor on the `nominal` model's speed."""
    vals, se, ok = out["values"], out["standard_errors"], out["identifiable"]
    res = {}
    for j, (u, s_) in enumerate(zip(params, sig)):
        v, e = float(vals[k + j]), float(se[k + j])
        if u.kind == "speed":
            v, e = v * searched, e * searched
            res["speed"] = dict(value=v, standard_error=e, prior_sigma=float(s_),
                                identifiable=bool(ok[k + j]), search=float(searched),
                                speed_rpm=float(nominal.speed) * v * 30 / np.pi)  # fmt: skip
        elif u.kind in ("damping", "preload"):
            res[u.kind] = dict(value=v, standard_error=e, prior_sigma=float(s_),
                               identifiable=bool(ok[k + j]))  # fmt: skip
        else:
            res[f"gain[{u.channel}]"] = dict(value=v, standard_error=e, prior_sigma=float(s_),
                                             identifiable=bool(ok[k + j]))  # fmt: skip
    for d in res.values():  # the data said something only where the error is under the prior
        d["informed"] = bool(d["identifiable"] and d["standard_error"] < 0.9 * d["prior_sigma"]
                             * d["value"])  # fmt: skip
    out["values"], out["standard_errors"], out["identifiable"] = vals[:k], se[:k], ok[:k]
    out["start_values"] = out["start_values"][:, :k]
    return res


__all__ = ["Nuisance", "NuisanceParameter"]

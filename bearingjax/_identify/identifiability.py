"""What the data can and cannot say: identifiability of the unknowns and their standard errors.

Before fitting (no simulation needed):

- an unknown whose component makes no line inside the measured band, or whose lines stand no
  higher than the band's noise floor (estimated from the bins away from every predicted line),
  cannot be identified: it is held at its starting value, never fitted;
- from a magnitude spectrum, the absolute phase of a component that shares its lines with no
  other component cannot be seen (time-shift invariance): held likewise.

After fitting, on the Gauss-Newton Hessian of the band residuals: a parameter the data do not
depend on, a phase that moves the data less than 1 % of its amplitude does, or parameters that
act on the data as one combination (inseparable) are flagged; the others get standard errors
from the residual variance.
"""

import dataclasses

import jax.numpy as jnp
import numpy as np

from .._waviness import COMPONENTS, LINE_FAMILY
from .misfit import (
    MIN_LINE_BINS,
    Unknown,
    is_amplitude,
    jacobians,
    line_frequencies,
    segment_spectra,
    set_values,
    template_values,
)
from .noise import Exclusions, band_sandwich, effective_averages_of, estimate_noise, median_factor
from .welch import DRAWN_SEGMENTS, noise_threshold, welch_sandwich

# A line is seen when its strongest bin stands this far above the channel's noise floor (the
# median of the bins away from predicted lines; Rayleigh noise exceeds 4x its median with
# probability ~1e-5 per bin).
LINE_SNR = 4.0
# ... the probability of that for noise alone, which sets the threshold of an averaged (Welch)
# spectrum, whose noise fluctuates less about its median: `line_snr`
LINE_FALSE = float(np.exp(-0.5 * (LINE_SNR * np.sqrt(2.0 * np.log(2.0))) ** 2))


def line_snr(measured) -> float:
    """How far over the floor's median a line must stand to be seen: 4x for one record, the
    Gamma's quantile of the same false-alarm probability for a Welch spectrum (1.7x for 11
    segments at 50 % overlap)."""
    if measured.welch is None:
        return LINE_SNR
    return noise_threshold(effective_averages_of(measured), LINE_FALSE) / median_factor(measured)


def active_components(waviness) -> set:
    """`(bearing, component, order)` of every waviness component (one of `COMPONENTS`)
    with a non-zero amplitude."""
    out = set()
    for k, w in enumerate(waviness):
        if w is None:
            continue
        for name in COMPONENTS:
            comp = getattr(w, name)
            amps = np.asarray(comp.amplitudes)
            for i, o in enumerate(comp.orders):
                if np.any(amps[..., i] != 0):
                    out.add((k, name, o))
    return out


def shares_lines(model, current, u, active, f, width) -> bool:
    """Whether another component with a non-zero amplitude makes a line within `width` (Hz)
    of a line of `u`'s component (then the magnitude there depends on their relative phase)."""
    if u.component == "balls" and u.ball is not None:
        amps = np.asarray(current[u.bearing].balls.amplitudes)
        col = amps[:, current[u.bearing].balls.orders.index(u.order)]
        if np.any(np.delete(col, u.ball) != 0):
            return True  # the other balls' waviness of this order makes the same lines
    own = (u.bearing, u.component, u.order)
    mine = line_frequencies(model, *u.lines_key, f)
    for k, comp, order in active:
        if (k, comp, order) == own or mine.size == 0:
            continue
        other = line_frequencies(model, k, LINE_FAMILY[comp], order, f)
        if other.size and np.min(np.abs(mine[:, None] - other[None, :])) <= width:
            return True
    return False


def noise_floor(measured, model, waviness, noise=None) -> dict:
    """Per channel: the noise floor as the median magnitude of noise (`sigma sqrt(2 ln 2)`, from
    [`bearingjax.estimate_noise`][] or the given `noise`), one value per bin; 0 where it
    cannot be estimated (fewer than 8 bins away from every predicted line)."""
    if noise is None:
        try:
            noise = estimate_noise(measured, model, waviness, Exclusions(detect=False))
        except ValueError:
            return {k: 0.0 for k in measured.channels}
    med = median_factor(measured)
    return {k: med * np.asarray(s) for k, s in noise.sigma.items()}


def unseen(model, measured, unknowns, waviness, band_bins, noise=None) -> dict:
    """`{index: reason}` of the unknowns the measured spectrum cannot inform: no line of
    their component inside the band, or every such line at or below the noise floor (of
    `noise`, a `NoiseFloor`, or estimated)."""
    f = np.asarray(measured.frequencies)
    df = measured.resolution
    floor = None
    out = {}
    for i, u in enumerate(unknowns):
        inside = line_frequencies(model, *u.lines_key, f)
        if inside.size == 0:
            every = line_frequencies(model, *u.lines_key)
            where = ", ".join(f"{x:.0f}" for x in every[:6]) or "none"
            out[i] = (
                f"none of its component's lines ({where} Hz) lies inside the measured band "
                f"({MIN_LINE_BINS * df:.0f} to {f[-1]:.0f} Hz); held at its starting value"
            )
            continue
        if floor is None:
            floor = noise_floor(measured, model, waviness, noise)
        near = np.zeros(f.shape, bool)
        for fl in inside:
            near |= np.abs(f - fl) <= band_bins * df
        snr = [
            np.max(np.abs(v)[near] / np.broadcast_to(floor[k], f.shape)[near])
            for k, v in measured.channels.items()
            if np.all(np.asarray(floor[k]) > 0)
        ]
        if snr and max(snr) < line_snr(measured):
            out[i] = (
                f"its lines stand at most {max(snr):.1f}x the noise floor of the measured "
                f"spectrum (needs {line_snr(measured):.3g}x); held at its starting value"
            )
    return out


def phases_unseen(model, measured, unknowns, start, band_bins) -> dict:
    """`{index: reason}` of phases a magnitude spectrum cannot see: time-shift invariance
    makes the magnitude of a line blind to the phase of the one component that makes it."""
    if measured.is_complex:
        return {}
    active = active_components(start)
    width = band_bins * measured.resolution
    return {
        i: (
            "an absolute phase cannot be seen in a magnitude spectrum: no other component "
            "shares its lines; held at its initial value; use an order-tracked (complex) "
            "spectrum"
        )
        for i, u in enumerate(unknowns)
        if u.kind == "phase"
        and not shares_lines(model, start, u, active, measured.frequencies, width)
    }


def inseparable(h, rcond=1e-10) -> np.ndarray:
    """Indices of the parameters in the (near-)null direction of the Gauss-Newton Hessian `h`,
    judged on its correlation form: parameters whose effects on the data are (nearly) the same
    combination, so that only that combination is identified."""
    d = np.sqrt(np.diag(h))
    ev, evec = np.linalg.eigh(h / np.outer(d, d))
    if ev[0] >= rcond * ev[-1]:
        return np.zeros(0, int)
    return np.where(np.abs(evec[:, 0]) > 0.3)[0]


@dataclasses.dataclass
class Assessment:
    """At the optimum: physical values, standard errors (NaN where not identifiable), flags,
    notes, the fitted waviness and the model spectra (one array per channel)."""

    values: np.ndarray
    standard_errors: np.ndarray
    identifiable: np.ndarray
    notes: list
    waviness: tuple
    spectra: dict
    information: dict = dataclasses.field(default_factory=dict)
    # over `pb.unknowns` (log amplitudes and factors, radians): the likelihood's expected
    # information with the priors, and the sandwich covariance of the estimate (NaN rows and
    # columns for the unknowns not identifiable); None for the log and linear misfits
    hessian: np.ndarray | None = None
    covariance: np.ndarray | None = None


def assess(pb, template, is_complex, theta) -> Assessment:
    """Standard errors (Gauss-Newton on the band residuals) and identifiability at `theta`.

    A phase is judged against what its own component's amplitude does to the data: that
    amplitude's column, either an unknown already or an extra ("twin") column. (In a complex
    spectrum a component's line is `a e^{i phi}` times its response: the phase and
    log-amplitude columns have the same norm, no twin is needed.)
    """
    unknowns = pb.unknowns
    p = len(unknowns)
    amp = is_amplitude(unknowns)
    values = np.where(amp, np.exp(theta), theta)
    current = set_values(template, unknowns, jnp.asarray(values))
    amp_col = {
        (u.bearing, u.component, u.order, u.ball): i
        for i, u in enumerate(unknowns)
        if u.kind == "amplitude"
    }
    twins, twin_col = [], {}
    for i, u in enumerate(unknowns):
        if u.kind == "phase" and not is_complex:
            key = (u.bearing, u.component, u.order, u.ball)
            if key in amp_col:
                twin_col[i] = amp_col[key]
            else:
                twin_col[i] = p + len(twins)
                twins.append(Unknown(u.bearing, u.component, u.order, "amplitude", u.ball))
    tw = template_values(current, twins) if twins else np.zeros(0)
    theta_ext = np.concatenate([theta, np.log(np.maximum(tw, 1e-30))])
    pb_ext = dataclasses.replace(pb, unknowns=unknowns + tuple(twins))
    r, jac, spectra, _, jac_sb = jacobians(jnp.asarray(theta_ext)[None], pb_ext)
    m = pb.band_size
    r_b = np.asarray(r[0])[:m]
    jac_ext = np.asarray(jac[0])[:m]
    h = jac_ext[:, :p].T @ jac_ext[:, :p]
    sens = np.sqrt(np.diag(h) / m)  # RMS residual change per unit log-amplitude or radian
    # the nuisances' priors: information 1/sigma^2 on their logarithms (what separates a gain
    # from the amplitude its channel alone informs)
    prior = np.zeros((p, p))
    for i, s_ in zip(pb.prior_index, np.asarray(pb.prior_sigma if pb.prior_index else [])):
        prior[i, i] = 1.0 / s_**2
    col_ext = np.sqrt(np.sum(jac_ext**2, axis=0))

    notes, identifiable = [], np.ones(p, bool)

    def flag(i, why):
        identifiable[i] = False
        notes.append(f"{unknowns[i].name}: not identifiable ({why})")

    for i in range(p):
        if i in twin_col and twin_col[i] >= p and tw[twin_col[i] - p] <= 0:
            flag(i, "its component's amplitude is zero")
        elif i in twin_col and col_ext[i] < 1e-2 * col_ext[twin_col[i]]:
            flag(i, "the data change less per radian than per 1 % of its amplitude")
        elif sens[i] < 1e-4:
            flag(i, "the data do not depend on it")
    idx = np.where(identifiable)[0]
    se_theta = np.full(p, np.nan)
    information, hess, cov = {}, None, None
    if idx.size:
        bad = idx[inseparable((h + prior)[np.ix_(idx, idx)])]
        for i in bad:
            flag(
                i,
                "not separable: produces the same lines as "
                + ", ".join(unknowns[j].name for j in bad if j != i),
            )
        idx = np.where(identifiable)[0]
        if idx.size and pb.misfit == "likelihood":
            band = np.asarray(pb.band)
            sb = np.stack([np.asarray(s[0])[band] for s in spectra])
            ds = np.asarray(jac_sb[0])[:, :, :p]
            if pb.averages > 1:
                mu = segment_spectra(theta, pb, min(pb.averages, DRAWN_SEGMENTS))
                hh, v, h_c = welch_sandwich(mu, np.real(ds), np.asarray(pb.sigma), band, pb.n,
                                            pb.hop, pb.averages, pb.k_eff)  # fmt: skip
            else:
                hh, v, h_c = band_sandwich(sb, ds, np.asarray(pb.sigma), band, pb.is_complex,
                                           pb.n)  # fmt: skip
            hh, v = hh + prior, v + prior  # a prior is one more independent observation
            hi = np.linalg.inv(hh[np.ix_(idx, idx)])
            cov = np.full((p, p), np.nan)
            cov[np.ix_(idx, idx)] = hi @ v[np.ix_(idx, idx)] @ hi
            se_theta[idx] = np.sqrt(np.diag(cov[np.ix_(idx, idx)]))
            hess = hh
            information = _information(pb, h_c, hh, idx, sb)
        elif idx.size:
            sigma2 = float(r_b @ r_b) / max(m - idx.size, 1)
            se_theta[idx] = np.sqrt(np.diag(sigma2 * np.linalg.inv(h[np.ix_(idx, idx)])))
    se = np.where(amp, values * se_theta, se_theta)
    values = np.where(amp, values, np.mod(values + np.pi, 2 * np.pi) - np.pi)
    fitted = {k: np.asarray(s[0]) for k, s in zip(pb.names, spectra)}
    for ch in information.get("silent", ()):
        notes.append(f"channel {ch}: carries none of the information on the unknowns (its "
                     "lines are under its noise); it does not move the fit")  # fmt: skip
    return Assessment(values, se, identifiable, notes, current, fitted, information, hess, cov)


def _information(pb, h_c, h, idx, sb) -> dict:
    """Per unknown, the share of its Fisher information each channel carries and the SNR of its
    lines per channel (the model's strongest band bin within 2 bins of them over the noise
    sigma there); the channels that carry under 1 % of every unknown's information."""
    share, snr = {}, {}
    band = np.asarray(pb.band)
    df = pb.rate / pb.n
    fb = band * df
    sig = np.asarray(pb.sigma)
    for i in idx:
        u = pb.unknowns[i]
        if not isinstance(u, Unknown):  # a nuisance: no lines of its own
            continue
        tot = h[i, i]
        share[u.name] = {
            k: float(h_c[c, i, i] / tot) if tot > 0 else 0.0 for c, k in enumerate(pb.names)
        }
        near = np.zeros(band.shape, bool)
        for fl in line_frequencies(pb.model, *u.lines_key):
            near |= np.abs(fb - fl) <= 2.0 * df
        snr[u.name] = {
            k: float(np.max(np.abs(sb[c])[near] / sig[c][near])) if near.any() else 0.0
            for c, k in enumerate(pb.names)
        }
    silent = [k for k in pb.names if all(sh[k] < 0.01 for sh in share.values())]
    return {"share": share, "snr": snr, "silent": silent}

"""Identify waviness from measured spectra by gradient descent (optax) through the whole
differentiable simulation, with Gauss-Newton standard errors and an identifiability check.

The unknowns are chosen waviness amplitudes and phases of chosen bearings; everything else is
known (the template). Amplitudes are parametrised by their logarithm (so they stay positive
without clipping), phases are free angles (periodic by construction: only cos/sin of them
enter the model). The loss compares model and measured spectra on bands around the lines
that the unknown components produce (Tables 3-5), on log amplitude (magnitude spectra) or on
the complex values (order-tracked spectra, phase referenced to the start of the record), plus
a small broadband term. Gradients are reverse mode through Diffrax (checkpointed) and the
implicit ball equilibria, never finite differences.
"""

import dataclasses
import io
import time
from dataclasses import dataclass, field

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optax

from ._dynamics import RotorModel, simulate
from ._frequencies import principal_lines
from ._io import atomic_write_bytes
from ._operating_point import SolverError
from ._spectrum import line_contexts

COMPONENTS = ("inner_radial", "outer_radial", "inner_axial", "outer_axial", "balls")
_LINE_COMPONENT = {"inner_radial": "inner", "inner_axial": "inner", "outer_radial": "outer",
                   "outer_axial": "outer", "balls": "ball"}


@dataclass(frozen=True)
class Unknown:
    """One unknown: `bearing` index, waviness `component` (one of ``COMPONENTS``), `order`,
    `kind` ``"amplitude"`` (m) or ``"phase"`` (rad). For ball waviness, `ball` selects one
    ball; None means the parameter is shared by all balls (their amplitudes are scaled together,
    or their phases shifted together)."""

    bearing: int
    component: str
    order: int
    kind: str = "amplitude"
    ball: int | None = None

    def __post_init__(self):
        if self.component not in COMPONENTS:
            raise ValueError(f"component must be one of {COMPONENTS}, got {self.component!r}")
        if self.kind not in ("amplitude", "phase"):
            raise ValueError(f"kind must be 'amplitude' or 'phase', got {self.kind!r}")

    @property
    def name(self) -> str:
        b = "" if self.ball is None else f" ball {self.ball}"
        return f"bearing {self.bearing} {self.component} l={self.order}{b} {self.kind}"


@dataclass(frozen=True)
class MeasuredSpectrum:
    """A measured single-sided spectrum on a uniform grid ``k df`` (k = 0..n-1), one array per
    channel (channel names as in :meth:`SimulationResult.channels`, e.g. ``"Fz[0]"``, ``"x"``).
    Complex values (`is_complex`) are order-tracked: phases referenced to the first sample."""

    frequencies: np.ndarray
    channels: dict
    is_complex: bool
    units: dict = field(default_factory=dict)

    def __post_init__(self):
        f = np.asarray(self.frequencies, float)
        if f.ndim != 1 or f.size < 8:
            raise ValueError(f"frequencies must be 1-D with >= 8 points, got shape {f.shape}")
        df = f[1] - f[0]
        if abs(f[0]) > 1e-9 * df or not np.allclose(np.diff(f), df, rtol=1e-6, atol=0):
            raise ValueError("frequencies must be a uniform grid starting at 0 Hz (k * df)")
        if not self.channels:
            raise ValueError("at least one channel is needed")
        for k, v in self.channels.items():
            v = np.asarray(v)
            if v.shape != f.shape:
                raise ValueError(f"channel {k!r} has shape {v.shape}, frequencies {f.shape}")
            if not np.all(np.isfinite(v)):
                raise ValueError(f"channel {k!r} contains NaN or inf")
            if not self.is_complex and np.any(np.iscomplex(v)):
                raise ValueError(f"channel {k!r} is complex but is_complex=False")

    @property
    def resolution(self) -> float:
        return float(self.frequencies[1] - self.frequencies[0])

    @property
    def n_samples(self) -> int:
        return 2 * (len(self.frequencies) - 1)

    @property
    def sample_rate(self) -> float:
        return self.n_samples * self.resolution

    def magnitude(self) -> "MeasuredSpectrum":
        """The same spectrum without phases."""
        return MeasuredSpectrum(self.frequencies, {k: np.abs(v) for k, v in self.channels.items()},
                                False, self.units)

    @classmethod
    def from_signals(cls, signals: dict, sample_rate: float, is_complex: bool = True,
                     units=None) -> "MeasuredSpectrum":
        """From time signals (dict of equal-length 1-D arrays) sampled at `sample_rate` (Hz)."""
        lens = {len(np.asarray(v)) for v in signals.values()}
        if len(lens) != 1:
            raise ValueError(f"all signals must have the same length, got {sorted(lens)}")
        n = lens.pop()
        if n % 2:
            raise ValueError(f"signals need an even number of samples, got {n}")
        f = np.fft.rfftfreq(n, 1.0 / sample_rate)
        ch = {k: np.asarray(_spectrum_jnp(jnp.asarray(np.asarray(v, float))))
              for k, v in signals.items()}
        if not is_complex:
            ch = {k: np.abs(v) for k, v in ch.items()}
        return cls(f, ch, is_complex, dict(units or {}))

    def save_npz(self, path):
        """Write atomically to an ``.npz`` file (read back by :meth:`load_npz`)."""
        d = {"frequencies": self.frequencies, "is_complex": np.array(self.is_complex)}
        d.update({f"channel:{k}": v for k, v in self.channels.items()})
        d.update({f"unit:{k}": np.array(u) for k, u in self.units.items()})
        buf = io.BytesIO()
        np.savez(buf, **d)
        return atomic_write_bytes(path, buf.getvalue())

    def save_csv(self, path):
        """Write atomically to a CSV file (read back by :meth:`load_csv`): a header
        ``frequency_hz,<chan>[,<chan>_imag]...``, one row per frequency."""
        cols, names = [np.asarray(self.frequencies, float)], ["frequency_hz"]
        for k, v in self.channels.items():
            v = np.asarray(v)
            cols.append(np.real(v).astype(float))
            names.append(k)
            if self.is_complex:
                cols.append(np.imag(v).astype(float))
                names.append(f"{k}_imag")
        buf = io.StringIO()
        np.savetxt(buf, np.column_stack(cols), delimiter=",", header=",".join(names),
                   comments="", fmt="%.17g")
        return atomic_write_bytes(path, buf.getvalue().encode())

    @classmethod
    def load_npz(cls, path, channels=None, units=None) -> "MeasuredSpectrum":
        """Read an ``.npz`` written by :meth:`save_npz` (keys ``frequencies``, ``channel:<name>``)."""
        z = np.load(path)
        if "frequencies" not in z:
            raise ValueError(f"{path}: no 'frequencies' array")
        ch = {k[8:]: z[k] for k in z.files if k.startswith("channel:")}
        u = {k[5:]: str(z[k]) for k in z.files if k.startswith("unit:")}
        return cls._select(np.asarray(z["frequencies"]), ch, bool(z["is_complex"]), u, channels,
                           units, path)

    @classmethod
    def load_csv(cls, path, channels=None, units=None) -> "MeasuredSpectrum":
        """Read a CSV with a header ``frequency_hz,<chan>[,<chan>_imag]...``: a channel with a
        ``_imag`` column is complex (real part in ``<chan>``)."""
        with open(path) as fh:
            header = [h.strip() for h in fh.readline().strip().split(",")]
        data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
        if data.shape[1] != len(header):
            raise ValueError(f"{path}: {data.shape[1]} columns but {len(header)} header names")
        if header[0] != "frequency_hz":
            raise ValueError(f"{path}: first column must be 'frequency_hz', got {header[0]!r}")
        cols = dict(zip(header, data.T))
        names = [h for h in header[1:] if not h.endswith("_imag")]
        is_complex = any(f"{n}_imag" in cols for n in names)
        ch = {n: cols[n] + 1j * cols[f"{n}_imag"] if f"{n}_imag" in cols else cols[n] for n in names}
        return cls._select(cols["frequency_hz"], ch, is_complex, {}, channels, units, path)

    @classmethod
    def _select(cls, f, ch, is_complex, u, channels, units, path):
        if channels is not None:
            missing = [c for c in channels if c not in ch]
            if missing:
                raise ValueError(f"{path}: missing channels {missing}; has {sorted(ch)}")
            ch = {c: ch[c] for c in channels}
        if units:
            for k, want in units.items():
                if k in u and u[k] != want:
                    raise ValueError(f"{path}: channel {k!r} is in {u[k]!r}, expected {want!r}")
        return cls(np.asarray(f, float), ch, is_complex, u)


def _spectrum_jnp(x):
    """Single-sided complex spectrum (Hann, mean removed): the one definition for measured
    signals and for the model, so that both are compared like for like."""
    w = jnp.hanning(x.shape[0])
    return jnp.fft.rfft((x - jnp.mean(x)) * w) * (2.0 / jnp.sum(w)).astype(jnp.complex128)


def _set(waviness, unknowns, values):
    """Put physical `values` (amplitudes in m, phases in rad) of the unknowns into a copy of the
    template waviness tuple."""
    ws = list(waviness)
    for u, v in zip(unknowns, values):
        w = ws[u.bearing]
        comp = getattr(w, u.component)
        if u.order not in comp.orders:
            raise ValueError(f"{u.name}: order {u.order} is not in the template {comp.orders}")
        i = comp.orders.index(u.order)
        leaf = "amplitudes" if u.kind == "amplitude" else "phases"
        arr = getattr(comp, leaf)
        if u.component == "balls":
            if u.ball is None:
                if u.kind == "amplitude":
                    # shared scale: keep the template's ball-to-ball pattern, set the mean
                    col = arr[:, i]
                    mean = jnp.mean(col)
                    new = arr.at[:, i].set(jnp.where(mean > 0, col / jnp.where(mean > 0, mean, 1.0), 1.0) * v)
                else:
                    col = arr[:, i]
                    new = arr.at[:, i].set(col - jnp.mean(col) + v)
            else:
                new = arr.at[u.ball, i].set(v)
        else:
            new = arr.at[i].set(v)
        w = eqx.tree_at(lambda w_, c=u.component, lf=leaf: getattr(getattr(w_, c), lf), w, new)
        ws[u.bearing] = w
    return tuple(ws)


def _values(template, unknowns):
    out = []
    for u in unknowns:
        comp = getattr(template[u.bearing], u.component)
        i = comp.orders.index(u.order)
        arr = comp.amplitudes if u.kind == "amplitude" else comp.phases
        if u.component == "balls":
            out.append(float(jnp.mean(arr[:, i]) if u.ball is None else arr[u.ball, i]))
        else:
            out.append(float(arr[i]))
    return np.array(out)


@dataclass
class IdentificationResult:
    """Result of :func:`identify`.

    - `unknowns`, `values` (physical units: m, rad), `standard_errors` (NaN where not
      identifiable), `identifiable` (bool per unknown) and `notes` (why not).
    - `loss_history` (per iteration, best start), `loss`, `starts` (final loss of every start).
    - `iterations`, `converged`, `message` (of the best start); `evaluations`: calls of the
      compiled loss-and-gradient (or Jacobian) program, each covering all starts.
    - `measured`, `fitted` (:class:`MeasuredSpectrum` of the model at the optimum), `waviness`.
    - `lines`: ``(frequency, label)`` of the lines of the unknowns' components (Table 3).
    - `start_values`: final values of every start (starts x fitted unknowns).
    """

    unknowns: list
    values: np.ndarray
    standard_errors: np.ndarray
    identifiable: np.ndarray
    notes: list
    loss_history: np.ndarray
    loss: float
    starts: np.ndarray
    measured: MeasuredSpectrum
    fitted: MeasuredSpectrum
    waviness: tuple
    wall_seconds: float
    evaluations: int
    iterations: int
    converged: bool
    message: str
    lines: list = field(default_factory=list)
    start_values: np.ndarray | None = None

    def table(self) -> str:
        rows = []
        for u, v, s, ok in zip(self.unknowns, self.values, self.standard_errors, self.identifiable):
            if u.kind == "amplitude":
                val = f"{v * 1e6:10.5f} um +- {s * 1e6:.5f}" if ok else f"{v * 1e6:10.5f} um (not identifiable)"
            else:
                val = f"{np.degrees(v):10.3f} deg +- {np.degrees(s):.3f}" if ok else "not identifiable"
            rows.append(f"{u.name:45s} {val}")
        rows.append(f"  {self.message}: {self.iterations} iterations, {self.evaluations} "
                    f"evaluations, loss {self.loss:.4e}, {self.wall_seconds:.1f} s")
        return "\n".join(rows + [f"  {n}" for n in self.notes])

    def plot(self, channel=None, fmax=4000.0):
        """Measured vs fitted spectrum of one channel, and the loss history."""
        import matplotlib.pyplot as plt

        ch = channel or next(iter(self.measured.channels))
        fig, ax = plt.subplots(1, 2, figsize=(11, 3.5), gridspec_kw={"width_ratios": [3, 1]})
        f = self.measured.frequencies
        sel = (f > 0) & (f <= fmax)
        ax[0].semilogy(f[sel], np.abs(self.measured.channels[ch])[sel], "k", lw=0.8, label="measured")
        ax[0].semilogy(f[sel], np.abs(self.fitted.channels[ch])[sel], "C1--", lw=0.8, label="fitted")
        # the unknowns' lines, one colour per component, each labelled with its family
        groups = list(dict.fromkeys(lab.split(":")[0] for _, lab in self.lines))
        top = np.max(np.abs(self.measured.channels[ch])[sel])
        for fl, lab in self.lines:
            if fl <= fmax:
                g = lab.split(":")[0]
                c = f"C{2 + groups.index(g) % 8}"
                ax[0].axvline(fl, color=c, lw=0.6, alpha=0.6, ls=":")
                ax[0].text(fl, top * 1.5, lab.split(": ")[-1], rotation=90, fontsize=6,
                           va="bottom", ha="center", color=c)
        for i, g in enumerate(groups):
            ax[0].plot([], [], color=f"C{2 + i % 8}", ls=":", label=g)
        if self.lines:
            ax[0].set_ylim(top=top * 3e3)  # room for the labels
        ax[0].set(xlabel="frequency (Hz)", ylabel=f"|{ch}|", title=f"channel {ch}")
        ax[0].legend(fontsize=7, loc="lower left")
        ax[1].semilogy(self.loss_history)
        ax[1].set(xlabel="iteration", ylabel="loss")
        for a in ax:
            a.grid(alpha=0.3)
        fig.tight_layout()
        return fig


# Floor of the log-amplitude misfit, relative to the strongest band bin of the channel: bins
# more than 60 dB below it count little, as below a measurement's dynamic range. (With a floor
# of 1e-6, bins at 1e-5 of the peak, at the edges of the Hann main lobe, dominated the misfit
# and carried the start-up transient, not the waviness.)
_FLOOR = 1e-3
# Lines below this many bins are left out of the bands: the lowest bins hold the start-up
# transient's drift and the removed mean.
_MIN_LINE_BINS = 4.0
_RIGID_CHANNELS = ("x", "y", "z", "theta_x", "theta_y")
_LOAD_CHANNELS = ("Fx", "Fy", "Fz", "Mx", "My")


def _channel_names(model) -> list:
    return list(_RIGID_CHANNELS) + [f"{n}[{k}]" for k in range(len(model.bearings))
                                    for n in _LOAD_CHANNELS]


def _component_lines(model, bearing, component, order, f) -> list:
    """Principal lines (Table 3, first two harmonics) of one waviness component (`component` in
    ``"inner"``/``"outer"``/``"ball"``) inside the measured band ``f``; lines below
    ``_MIN_LINE_BINS`` bins are left out."""
    df = f[1] - f[0]
    return [ln for ln in principal_lines(line_contexts(model)[bearing], component, order, 2)
            if _MIN_LINE_BINS * df < ln.frequency < f[-1]]


def _line_frequencies(model, bearing, component, order, f) -> np.ndarray:
    return np.array([ln.frequency for ln in _component_lines(model, bearing, component, order, f)])


def _labelled_lines(model, unknowns, f) -> list:
    """``(frequency, label)`` of the unknowns' lines inside the band, for plots."""
    return [(float(ln.frequency), f"b{k} {comp} l={order}: {ln.label} {ln.frequency:.0f} Hz "
             f"{ln.direction}")
            for k, comp, order in sorted({(u.bearing, _LINE_COMPONENT[u.component], u.order)
                                          for u in unknowns})
            for ln in _component_lines(model, k, comp, order, f)]


def _active_components(waviness) -> set:
    """``(bearing, component, order)`` of every waviness component (one of ``COMPONENTS``)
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


def _bands(model, unknowns, measured, half_width_bins):
    """Bins within +-`half_width_bins` of the lines of the unknowns' components."""
    f = measured.frequencies
    df = measured.resolution
    mask = np.zeros(f.shape, bool)
    for k, comp, order in {(u.bearing, _LINE_COMPONENT[u.component], u.order) for u in unknowns}:
        for fl in _line_frequencies(model, k, comp, order, f):
            mask |= np.abs(f - fl) <= half_width_bins * df
    if not mask.any():
        raise ValueError("the unknown components produce no line inside the measured band "
                         f"(0 to {f[-1]:.0f} Hz in {df:.1f} Hz bins)")
    return mask


class _Problem(eqx.Module):
    """Everything the loss needs, as a pytree: arrays are traced, the structure is static, so
    the compiled loss is reused by every identification of the same structure (e.g. the noise
    seeds of a Monte Carlo study)."""

    model: RotorModel
    template: tuple
    measured: tuple  # one spectrum per channel
    scale: jax.Array  # per channel: the largest measured amplitude in the bands
    broad_scale: jax.Array  # per channel: the largest measured amplitude above the lowest bins
    band: jax.Array  # indices of the band bins
    broadband_weight: jax.Array
    unknowns: tuple = eqx.field(static=True)
    names: tuple = eqx.field(static=True)
    is_complex: bool = eqx.field(static=True)
    log_amplitude: bool = eqx.field(static=True)
    n: int = eqx.field(static=True)
    rate: float = eqx.field(static=True)
    transient: float = eqx.field(static=True)
    rtol: float = eqx.field(static=True)
    atol: float = eqx.field(static=True)

    @property
    def band_size(self) -> int:
        return int(self.band.shape[0]) * len(self.names) * (2 if self.is_complex else 1)


def _make_problem(model, measured, template, unknowns, fitted, transient, band_bins,
                  broadband_weight, rtol, atol, amplitude="log") -> _Problem:
    """The loss's pytree: bands around the lines of `unknowns`, parameters `fitted`."""
    names = tuple(measured.channels)
    mask = _bands(model, unknowns, measured, band_bins)
    dtype = complex if measured.is_complex else float
    pb = _Problem(
        model=model, template=tuple(template),
        measured=tuple(jnp.asarray(np.asarray(measured.channels[k], dtype)) for k in names),
        scale=jnp.asarray([np.max(np.abs(measured.channels[k])[mask]) for k in names], float),
        broad_scale=jnp.asarray([np.max(np.abs(measured.channels[k])[int(_MIN_LINE_BINS):])
                                 for k in names], float),
        band=jnp.asarray(np.nonzero(mask)[0]), broadband_weight=jnp.asarray(float(broadband_weight)),
        unknowns=tuple(fitted), names=names, is_complex=bool(measured.is_complex),
        log_amplitude=amplitude == "log",
        n=measured.n_samples, rate=float(measured.sample_rate), transient=float(transient),
        rtol=float(rtol), atol=float(atol),
    )
    if np.any(np.asarray(pb.scale) <= 0):
        raise ValueError("a measured channel is zero in every band of the unknowns' lines")
    return pb


def _is_amp(unknowns) -> np.ndarray:
    return np.array([u.kind == "amplitude" for u in unknowns])


def _to_values(theta, unknowns):
    return jnp.where(jnp.asarray(_is_amp(unknowns)), jnp.exp(theta), theta)


def _model_spectra(theta, pb: _Problem, adjoint):
    w = _set(pb.template, pb.unknowns, _to_values(theta, pb.unknowns))
    res = simulate(pb.model, w, duration=pb.n / pb.rate, transient=pb.transient,
                   sample_rate=pb.rate, rtol=pb.rtol, atol=pb.atol, throw=False, adjoint=adjoint)
    ch = res.channels()
    return tuple(_spectrum_jnp(ch[k]) for k in pb.names), jnp.all(res.success)


def _residual_parts(spectra, pb: _Problem):
    """Band residuals (the noise model: log amplitude, or real and imaginary parts, normalised
    by the channel's largest band amplitude) and broadband residuals (linear amplitude,
    normalised by the channel's largest amplitude, so that a strong line of a known component
    elsewhere in the spectrum does not swamp the bands)."""
    band, broad = [], []
    for i, (s, m) in enumerate(zip(spectra, pb.measured)):
        sc = pb.scale[i]
        if pb.is_complex:
            r = (s - m) / sc.astype(s.dtype)
            band += [jnp.real(r)[pb.band], jnp.imag(r)[pb.band]]
        elif pb.log_amplitude:
            r = jnp.log(jnp.abs(s) / sc + _FLOOR) - jnp.log(jnp.abs(m) / sc + _FLOOR)
            band.append(r[pb.band])
        else:
            band.append(((jnp.abs(s) - jnp.abs(m)) / sc)[pb.band])
        broad.append((jnp.abs(s) - jnp.abs(m)) / pb.broad_scale[i])
    return jnp.concatenate(band), jnp.concatenate(broad)


def _residual_vector(spectra, pb):
    b, r = _residual_parts(spectra, pb)
    return jnp.concatenate([b, jnp.sqrt(pb.broadband_weight) * r])


def _loss_of(r, ok, pb):
    """0.5 * (|band residuals|^2 + w |broadband residuals|^2) / (number of band residuals)
    from the residual vector `r`; +inf where the simulation failed (so a step is refused)."""
    return jnp.where(ok, 0.5 * jnp.sum(r**2) / pb.band_size, jnp.inf)


def _loss(theta, pb):
    spectra, ok = _model_spectra(theta, pb, None)
    return _loss_of(_residual_vector(spectra, pb), ok, pb)


@eqx.filter_jit
def _values_and_grads(thetas, pb):
    """Loss and its gradient (reverse mode through Diffrax and the implicit ball equilibria)
    for a batch of starts, in one compiled program."""
    return jax.vmap(jax.value_and_grad(_loss), in_axes=(0, None))(thetas, pb)


@eqx.filter_jit
def _forward(thetas, pb):
    """Loss and model spectra for a batch of points (no derivatives)."""

    def one(theta):
        spectra, ok = _model_spectra(theta, pb, None)
        return _loss_of(_residual_vector(spectra, pb), ok, pb), spectra

    return jax.vmap(one)(thetas)


@eqx.filter_jit
def _jacobians(thetas, pb):
    """Residual vectors, their Jacobians (forward mode: Diffrax ``ForwardMode``, one tangent
    per unknown), the model spectra and the losses, for a batch of points."""

    def one(theta):
        def r(t):
            spectra, ok = _model_spectra(t, pb, diffrax.ForwardMode())
            vec = _residual_vector(spectra, pb)
            return vec, (vec, spectra, ok)

        jac, (vec, spectra, ok) = jax.jacfwd(r, has_aux=True)(theta)
        return vec, jac, spectra, _loss_of(vec, ok, pb)

    return jax.vmap(one)(thetas)


def identify(
    model: RotorModel,
    measured: MeasuredSpectrum,
    unknowns: list,
    template: tuple,
    initial=None,
    *,
    transient: float = 0.02,
    optimiser: str = "levenberg-marquardt",
    steps: int = 40,
    learning_rate: float = 0.05,
    starts: int = 1,
    seed: int = 0,
    band_bins: float = 2.0,
    amplitude: str = "log",
    broadband_weight: float = 1e-3,
    rtol: float = 1e-7,
    atol: float = 1e-9,
    tolerance: float = 1e-3,
    xtol: float = 1e-5,
    progress: bool = True,
) -> "IdentificationResult":
    """Identify waviness amplitudes/phases from a measured spectrum.

    **Arguments:**
    - `model`: :class:`RotorModel` of the spindle (:func:`prepare`).
    - `measured`: :class:`MeasuredSpectrum` (magnitude or complex). Its grid fixes the record:
      duration ``1/df`` and sample rate ``n df``; the simulation runs `transient` seconds first.
    - `unknowns`: list of :class:`Unknown`.
    - `template`: waviness tuple (one :class:`Waviness` per bearing) holding the known values
      and the structure (orders) of the unknown ones.
    - `initial`: starting values (physical units: m, rad), default the template's.
    - `optimiser`:
        - ``"levenberg-marquardt"`` (default): Gauss-Newton steps with Marquardt's damping on
          the forward-mode Jacobian of the residuals (the same Jacobian gives the standard
          errors). The misfit is a sum of squares of few unknowns, the case Gauss-Newton is
          made for: 3 iterations on twin experiments 1 and 2 against 8-12 for L-BFGS, and
          the fastest in wall time (``experiments/benchmark_identify.py``);
        - ``"lbfgs"``: optax L-BFGS directions with a backtracking (Armijo) line search and
          expansion; every trial point is one evaluation of one compiled loss-and-gradient
          program (reverse mode);
        - ``"adam"``: optax Adam with an exponentially decaying learning rate `learning_rate`.
    - `steps`: most iterations.
    - `starts`: number of starts; extra starts draw the unknown phases uniformly at random and
      scale the starting amplitudes by random factors in [1/2, 2] (multi-start), all evaluated
      together with ``vmap`` in one compiled program; the best is returned.
    - `band_bins`: half-width of the bands around the unknowns' lines (bins).
    - `amplitude`: misfit of a magnitude spectrum in the bands: ``"log"`` (default; relative
      errors, every line counts, floor 60 dB below the strongest band bin) or ``"linear"``
      (absolute errors, normalised by the strongest band bin: the strong lines dominate).
      Complex spectra are always compared on their real and imaginary parts.
    - `broadband_weight`: weight of the whole-spectrum term (linear amplitude).
    - `rtol`, `atol`: tolerances of the simulation.
    - `tolerance`: stop when an iteration lowers the loss by less than this fraction of it (at
      the optimum the loss is the noise; 1e-3 leaves an error of about 0.03 standard errors).
    - `xtol`: or when no unknown moves by more than this (log amplitude, or radians).
    - `progress`: print iteration, loss, parameters and time.

    **Returns:** :class:`IdentificationResult`.

    The first call with a given structure (model, unknowns, template orders, channels, grid)
    compiles the loss and its derivatives (about 20-40 s); later calls of the same structure
    reuse them.
    """
    t_start = time.perf_counter()
    if not unknowns:
        raise ValueError("unknowns: give at least one parameter to identify")
    unknowns = tuple(unknowns)
    template = tuple(template)
    nb = len(model.bearings)
    if len(template) != nb:
        raise ValueError(f"template: one Waviness (or None) per bearing ({nb}), got {len(template)}")
    for u in unknowns:
        if not 0 <= u.bearing < nb:
            raise ValueError(f"{u.name}: bearing must be in 0..{nb - 1}")
        if template[u.bearing] is None:
            raise ValueError(f"{u.name}: the template has no waviness for bearing {u.bearing}")
        comp = getattr(template[u.bearing], u.component)
        if u.order not in comp.orders:
            raise ValueError(f"{u.name}: order {u.order} is not in the template {comp.orders}; "
                             "give the template every unknown component (any starting value)")
        if u.component == "balls" and u.ball is not None and not 0 <= u.ball < comp.amplitudes.shape[0]:
            raise ValueError(f"{u.name}: ball must be in 0..{comp.amplitudes.shape[0] - 1}")
    if len(set(unknowns)) != len(unknowns):
        raise ValueError("unknowns: each parameter may appear only once")
    valid = _channel_names(model)
    bad = [k for k in measured.channels if k not in valid]
    if bad:
        raise ValueError(f"measured channels {bad} are not model channels; valid: {valid}")
    if optimiser not in ("lbfgs", "adam", "levenberg-marquardt"):
        raise ValueError("optimiser must be 'lbfgs', 'adam' or 'levenberg-marquardt', got "
                         f"{optimiser!r}")
    if starts < 1 or steps < 1:
        raise ValueError(f"starts ({starts}) and steps ({steps}) must be >= 1")
    if transient < 0:
        raise ValueError(f"transient must be >= 0 s, got {transient}")
    if amplitude not in ("log", "linear"):
        raise ValueError(f"amplitude must be 'log' or 'linear', got {amplitude!r}")

    is_amp = _is_amp(unknowns)
    x0 = _values(template, unknowns) if initial is None else np.asarray(initial, float).reshape(-1)
    if x0.shape != (len(unknowns),):
        raise ValueError(f"initial: {len(unknowns)} values (one per unknown), got {x0.size}")
    if np.any(x0[is_amp] <= 0):
        raise ValueError("initial amplitudes must be > 0 (amplitudes are fitted as logarithms)")

    # Time-shift invariance: the magnitude of a line is blind to the phase of the one component
    # that makes it. Such phases are held at their initial values, not fitted: what little a
    # simulated record says about them comes from the start-up transient and window leakage,
    # not from the waviness.
    held = {}
    if not measured.is_complex:
        start = _set(template, unknowns, jnp.asarray(x0))
        active = _active_components(start)
        for i, u in enumerate(unknowns):
            if u.kind == "phase" and not _shares_lines(model, start, u, active,
                                                       measured.frequencies,
                                                       band_bins * measured.resolution):
                held[i] = ("an absolute phase cannot be seen in a magnitude spectrum: no other "
                           "component shares its lines; held at its initial value; use an "
                           "order-tracked (complex) spectrum")
    fit = [i for i in range(len(unknowns)) if i not in held]
    if held:
        template = _set(template, [unknowns[i] for i in held], jnp.asarray(x0[list(held)]))
    sub = tuple(unknowns[i] for i in fit) or unknowns  # (all held: evaluate, fit nothing)

    pb = _make_problem(model, measured, template, unknowns, sub, transient, band_bins,
                       broadband_weight, rtol, atol, amplitude)
    names = pb.names

    x_sub = x0[fit] if fit else x0
    sub_amp = _is_amp(sub)
    theta0 = np.where(sub_amp, np.log(np.where(sub_amp, x_sub, 1.0)), x_sub)
    rng = np.random.default_rng(seed)
    thetas = [theta0]
    for _ in range(starts - 1):
        t = theta0.copy()
        t[~sub_amp] = rng.uniform(-np.pi, np.pi, (~sub_amp).sum())
        t[sub_amp] += rng.uniform(-np.log(2.0), np.log(2.0), sub_amp.sum())
        thetas.append(t)
    thetas = np.stack(thetas)

    if progress:
        print(f"  identify: {len(fit)} unknowns fitted ({len(held)} held), {starts} start(s), "
              f"{optimiser}; {pb.band_size} band residuals in {len(names)} channel(s); the "
              "first call of a structure compiles (tens of seconds)", flush=True)
    # optax's L-BFGS mixes int32 and int64 counters, which strict dtype promotion refuses:
    # run the optimiser under standard promotion (our own code is strict-clean).
    with jax.numpy_dtype_promotion("standard"):
        if fit:
            run = _lbfgs_or_adam if optimiser != "levenberg-marquardt" else _levenberg_marquardt
            thetas, losses, history, iters, evals, message = run(
                pb, thetas, optimiser=optimiser, steps=steps, learning_rate=learning_rate,
                tolerance=tolerance, xtol=xtol, progress=progress, t_start=t_start)
    if fit:
        best = int(np.nanargmin(np.where(np.isfinite(losses), losses, np.nan)))
        res = _finish(pb, template, measured, thetas[best], losses, history[:, best],
                      iters[best], evals, message[best], t_start)
        sv = np.array(jax.vmap(lambda t: _to_values(t, sub))(jnp.asarray(thetas)))
        sv[:, ~sub_amp] = np.mod(sv[:, ~sub_amp] + np.pi, 2 * np.pi) - np.pi
        res = dataclasses.replace(res, start_values=sv)
    else:  # every unknown is held: one forward evaluation for the fitted spectrum
        loss, spectra = _forward(jnp.asarray(thetas[:1]), pb)
        loss = np.asarray(loss)
        fitted = {k: np.asarray(v[0]) for k, v in zip(pb.names, spectra)}
        res = IdentificationResult(
            unknowns=list(unknowns), values=x0, standard_errors=np.full(len(x0), np.nan),
            identifiable=np.zeros(len(x0), bool), notes=[], loss_history=loss,
            loss=float(loss[0]), starts=loss, measured=measured,
            fitted=MeasuredSpectrum(measured.frequencies, {k: np.abs(v) for k, v in fitted.items()},
                                    False),
            waviness=template, wall_seconds=0.0, evaluations=1, iterations=0, converged=True,
            message="nothing to fit")
    res = dataclasses.replace(res, lines=_labelled_lines(model, unknowns, measured.frequencies),
                              wall_seconds=time.perf_counter() - t_start)
    if not held:
        return res
    values, se = x0.copy(), np.full(len(unknowns), np.nan)
    ident = np.zeros(len(unknowns), bool)
    if fit:
        values[fit], se[fit], ident[fit] = res.values, res.standard_errors, res.identifiable
    values = np.where(is_amp, values, np.mod(values + np.pi, 2 * np.pi) - np.pi)
    notes = [f"{unknowns[i].name}: not identifiable ({why})" for i, why in held.items()]
    return dataclasses.replace(res, unknowns=list(unknowns), values=values, standard_errors=se,
                               identifiable=ident, notes=notes + (res.notes if fit else []))


def _print(it, losses, thetas, unknowns, t_start, extra=""):
    best = int(np.argmin(losses))
    shown = ", ".join(f"{v:.5g}" for v in np.asarray(_to_values(thetas[best], unknowns)))
    print(f"  identify: iteration {it:3d}  loss {losses[best]:.5e}  parameters [{shown}]  "
          f"{time.perf_counter() - t_start:6.1f} s{extra}", flush=True)


def _start(vals, thetas, pb, progress, t_start):
    """Check the starting losses; the per-start bookkeeping of an optimiser: done flags,
    messages, loss history, iteration counts."""
    if not np.any(np.isfinite(vals)):
        raise SolverError("identify: the simulation fails at every starting point (max_steps "
                          "reached or a ball equilibrium failed); check the initial values")
    done = ~np.isfinite(vals)
    message = np.array(["simulation failed at the start" if d else "most iterations reached"
                        for d in done], dtype=object)
    if progress:
        _print(0, vals, thetas, pb.unknowns, t_start)
    return done, message, [vals.copy()], np.zeros(len(vals), int)


def _converged(old, new, step, tolerance, xtol):
    """A small decrease (an increase, which only Adam accepts, does not count) or a tiny step."""
    return ((old >= new) & (old - new <= tolerance * np.abs(new))) | (
        np.max(np.abs(step), axis=-1) <= xtol)


def _lbfgs_or_adam(pb, thetas, *, optimiser, steps, learning_rate, tolerance, xtol, progress,
                   t_start):
    """optax L-BFGS (unit step, Armijo backtracking driven from Python, so that every trial
    point is a call of the one compiled loss-and-gradient program) or optax Adam."""
    if optimiser == "lbfgs":
        opt = optax.lbfgs(linesearch=None)
    else:
        opt = optax.adam(optax.exponential_decay(learning_rate, max(steps // 4, 1), 0.5))
    update = eqx.filter_jit(jax.vmap(opt.update))
    states = jax.vmap(opt.init)(jnp.asarray(thetas))
    vals, grads = (np.asarray(a) for a in _values_and_grads(jnp.asarray(thetas), pb))
    done, message, history, iters = _start(vals, thetas, pb, progress, t_start)
    n = thetas.shape[0]
    evals = 1
    small = np.zeros(n, int)
    for it in range(1, steps + 1):
        upd, new_states = update(jnp.asarray(grads), states, jnp.asarray(thetas))
        upd = np.asarray(upd)
        slope = np.sum(upd * grads, axis=1)
        if optimiser == "lbfgs":
            # Not a descent direction (memory spoilt by noise): steepest descent, scaled to a
            # step of 0.1 in the largest unknown.
            bad = ~(slope < 0)
            if np.any(bad):
                g = grads[bad]
                upd[bad] = -0.1 * g / np.maximum(np.max(np.abs(g), axis=1, keepdims=True), 1e-300)
                slope[bad] = np.sum(upd[bad] * grads[bad], axis=1)
        alpha = np.ones(n)
        pending = ~done
        new_t, new_v, new_g = thetas.copy(), vals.copy(), grads.copy()
        for _ in range(12 if optimiser == "lbfgs" else 1):
            trial = np.where(pending[:, None], thetas + alpha[:, None] * upd, thetas)
            tv, tg = (np.asarray(a) for a in _values_and_grads(jnp.asarray(trial), pb))
            evals += 1
            ok = pending & np.isfinite(tv) & ((tv <= vals + 1e-4 * alpha * slope)
                                              | (optimiser == "adam"))
            new_t[ok], new_v[ok], new_g[ok] = trial[ok], tv[ok], tg[ok]
            pending &= ~ok
            if not pending.any():
                break
            alpha = np.where(pending, 0.25 * alpha, alpha)
        if optimiser == "lbfgs":
            # Expansion: while the accepted point is still steep along the direction (the
            # curvature condition of Wolfe fails), try a longer step.
            grow = ~done & ~pending & (alpha == 1.0)
            for _ in range(3):
                grow &= np.sum(new_g * upd, axis=1) < 0.9 * slope
                if not grow.any():
                    break
                alpha = np.where(grow, 4.0 * alpha, alpha)
                trial = np.where(grow[:, None], thetas + alpha[:, None] * upd, thetas)
                tv, tg = (np.asarray(a) for a in _values_and_grads(jnp.asarray(trial), pb))
                evals += 1
                ok = grow & np.isfinite(tv) & (tv < new_v) & (tv <= vals + 1e-4 * alpha * slope)
                new_t[ok], new_v[ok], new_g[ok] = trial[ok], tv[ok], tg[ok]
                grow &= ok
        moved = ~done & ~pending
        stuck = ~done & pending  # no decrease along the direction: at the noise floor
        small = np.where(moved & _converged(vals, new_v, new_t - thetas, tolerance, xtol),
                         small + 1, 0)
        # Two small iterations in a row (one can be a short step along a poor direction).
        conv = moved & (small >= 2)
        keep = jnp.asarray(moved)
        states = jax.tree.map(
            lambda a, b: jnp.where(keep.reshape((-1,) + (1,) * (a.ndim - 1)), a, b)
            if hasattr(a, "ndim") and a.ndim >= 1 and a.shape[0] == n else a,
            new_states, states)
        thetas, vals, grads = new_t, new_v, new_g
        iters[~done] = it
        message[conv] = "converged (loss or step below tolerance)"
        message[stuck] = "converged (the line search cannot lower the loss: noise floor)"
        done |= conv | stuck
        history.append(vals.copy())
        if progress:
            _print(it, vals, thetas, pb.unknowns, t_start)
        if done.all():
            break
    return thetas, vals, np.array(history), iters, evals, message


def _levenberg_marquardt(pb, thetas, *, steps, tolerance, xtol, progress, t_start, **_):
    """Gauss-Newton with Marquardt's damping; each trial point costs one forward-mode Jacobian,
    which is kept for the next step when the trial is accepted."""
    m = pb.band_size
    r, jac, vals = _np_jac(thetas, pb)
    done, message, history, iters = _start(vals, thetas, pb, progress, t_start)
    n = thetas.shape[0]
    lam = np.full(n, 1e-3)
    evals = 1
    for it in range(1, steps + 1):
        step = np.zeros_like(thetas)
        pred = np.zeros(n)
        for s in np.where(~done)[0]:
            a = jac[s].T @ jac[s]
            g = jac[s].T @ r[s]
            d = np.maximum(np.diag(a), 1e-12 * np.max(np.diag(a)))
            step[s] = -np.linalg.solve(a + lam[s] * np.diag(d), g)
            # decrease of the loss that the linearised model promises for the undamped
            # (Gauss-Newton) step: 0.5 g^T A^-1 g
            pred[s] = -0.5 * g @ np.linalg.lstsq(a, -g, rcond=None)[0] / m
        # The linear model promises less than `tolerance` of the loss, or a tiny step: done.
        conv = ~done & ((pred <= tolerance * vals) | (np.max(np.abs(step), axis=1) <= xtol))
        message[conv] = "converged (predicted decrease or step below tolerance)"
        done |= conv
        if done.all():
            break
        trial = thetas + step
        tr, tj, tv = _np_jac(trial, pb)
        evals += 1
        acc = ~done & (tv < vals)
        thetas = np.where(acc[:, None], trial, thetas)
        r = np.where(acc[:, None], tr, r)
        jac = np.where(acc[:, None, None], tj, jac)
        vals = np.where(acc, tv, vals)
        lam = np.where(acc, lam / 3.0, lam * 4.0)
        stuck = ~done & ~acc & (lam > 1e6)
        iters[~done] = it
        message[stuck] = "converged (no damped step lowers the loss: noise floor)"
        done |= stuck
        history.append(vals.copy())
        if progress:
            _print(it, vals, thetas, pb.unknowns, t_start, f"  lambda {lam[int(np.argmin(vals))]:.1e}")
        if done.all():
            break
    return thetas, vals, np.array(history), iters, evals, message


def _np_jac(thetas, pb):
    r, jac, _, loss = _jacobians(jnp.asarray(thetas), pb)
    return np.asarray(r), np.asarray(jac), np.asarray(loss)


def _finish(pb, template, measured, theta, losses, history, iterations, evals, message, t_start):
    """Standard errors (Gauss-Newton on the band residuals), identifiability, fitted spectra."""
    unknowns = pb.unknowns
    p = len(unknowns)
    is_amp = _is_amp(unknowns)
    values = np.asarray(_to_values(jnp.asarray(theta), unknowns))
    current = _set(template, unknowns, jnp.asarray(values))
    # A phase is judged against what its own component's amplitude does to the data: that
    # amplitude's column, either an unknown already or an extra ("twin") column.
    amp_col = {(u.bearing, u.component, u.order, u.ball): i for i, u in enumerate(unknowns)
               if u.kind == "amplitude"}
    twins, twin_col = [], {}
    for i, u in enumerate(unknowns):
        # (In a complex spectrum a component's line is a e^{i phi} times its response: the
        # phase and log-amplitude columns have the same norm, no twin is needed.)
        if u.kind == "phase" and not measured.is_complex:
            key = (u.bearing, u.component, u.order, u.ball)
            if key in amp_col:
                twin_col[i] = amp_col[key]
            else:
                twin_col[i] = p + len(twins)
                twins.append(Unknown(u.bearing, u.component, u.order, "amplitude", u.ball))
    tw = _values(current, twins) if twins else np.zeros(0)
    theta_ext = np.concatenate([theta, np.log(np.maximum(tw, 1e-30))])
    pb_ext = dataclasses.replace(pb, unknowns=unknowns + tuple(twins))
    r, jac, spectra, _ = _jacobians(jnp.asarray(theta_ext)[None], pb_ext)
    m = pb.band_size
    r_b = np.asarray(r[0])[:m]
    jac_ext = np.asarray(jac[0])[:m]
    jac_b = jac_ext[:, :p]
    h = jac_b.T @ jac_b
    sens = np.sqrt(np.diag(h) / m)  # RMS residual change per unit log-amplitude or radian
    col_ext = np.sqrt(np.sum(jac_ext**2, axis=0))

    notes, identifiable = [], np.ones(p, bool)

    def flag(i, why):
        identifiable[i] = False
        notes.append(f"{unknowns[i].name}: not identifiable ({why})")

    for i, u in enumerate(unknowns):
        if i in twin_col and twin_col[i] >= p and tw[twin_col[i] - p] <= 0:
            flag(i, "its component's amplitude is zero")
        elif i in twin_col and col_ext[i] < 1e-2 * col_ext[twin_col[i]]:
            flag(i, "the data change less per radian than per 1 % of its amplitude")
        elif sens[i] < 1e-4:
            flag(i, "the data do not depend on it")
    idx = np.where(identifiable)[0]
    se_theta = np.full(p, np.nan)
    if idx.size:
        bad = idx[_inseparable(h[np.ix_(idx, idx)])]
        for i in bad:
            flag(i, "not separable: produces the same lines as "
                 + ", ".join(unknowns[j].name for j in bad if j != i))
        idx = np.where(identifiable)[0]
        hs = h[np.ix_(idx, idx)]
        if idx.size:
            sigma2 = float(r_b @ r_b) / max(m - idx.size, 1)
            se_theta[idx] = np.sqrt(np.diag(sigma2 * np.linalg.inv(hs)))
    se = np.where(is_amp, values * se_theta, se_theta)
    values = np.where(is_amp, values, np.mod(values + np.pi, 2 * np.pi) - np.pi)
    fitted = {k: np.asarray(s[0]) for k, s in zip(pb.names, spectra)}
    if not measured.is_complex:
        fitted = {k: np.abs(v) for k, v in fitted.items()}
    return IdentificationResult(
        unknowns=list(unknowns), values=values, standard_errors=se, identifiable=identifiable,
        notes=notes, loss_history=np.asarray(history), loss=float(losses[np.argmin(losses)]),
        starts=np.asarray(losses), measured=measured,
        fitted=MeasuredSpectrum(measured.frequencies, fitted, measured.is_complex),
        waviness=current, wall_seconds=time.perf_counter() - t_start, evaluations=int(evals),
        iterations=int(iterations), converged=str(message).startswith("converged"),
        message=str(message),
    )


def _inseparable(h, rcond=1e-10) -> np.ndarray:
    """Indices of the parameters in the (near-)null direction of the Gauss-Newton Hessian `h`,
    judged on its correlation form: parameters whose effects on the data are (nearly) the same
    combination, so that only that combination is identified."""
    d = np.sqrt(np.diag(h))
    ev, evec = np.linalg.eigh(h / np.outer(d, d))
    if ev[0] >= rcond * ev[-1]:
        return np.zeros(0, int)
    return np.where(np.abs(evec[:, 0]) > 0.3)[0]


def _shares_lines(model, current, u, active, f, width) -> bool:
    """Whether another component with a non-zero amplitude makes a line within `width` (Hz)
    of a line of `u`'s component (then the magnitude there depends on their relative phase)."""
    if u.component == "balls" and u.ball is not None:
        amps = np.asarray(current[u.bearing].balls.amplitudes)
        col = amps[:, current[u.bearing].balls.orders.index(u.order)]
        if np.any(np.delete(col, u.ball) != 0):
            return True  # the other balls' waviness of this order makes the same lines
    own = (u.bearing, u.component, u.order)
    mine = _line_frequencies(model, u.bearing, _LINE_COMPONENT[u.component], u.order, f)
    for k, comp, order in active:
        if (k, comp, order) == own or mine.size == 0:
            continue
        other = _line_frequencies(model, k, _LINE_COMPONENT[comp], order, f)
        if other.size and np.min(np.abs(mine[:, None] - other[None, :])) <= width:
            return True
    return False

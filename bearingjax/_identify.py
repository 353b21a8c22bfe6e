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

import os
import tempfile
import time
from dataclasses import dataclass, field

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optax

from ._dynamics import RotorModel, simulate
from ._spectrum import candidate_lines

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
        ch = {k: np.asarray(_spectrum_np(np.asarray(v, float))) for k, v in signals.items()}
        if not is_complex:
            ch = {k: np.abs(v) for k, v in ch.items()}
        return cls(f, ch, is_complex, dict(units or {}))

    def save_npz(self, path):
        """Write atomically to an ``.npz`` file."""
        d = {"frequencies": self.frequencies, "is_complex": np.array(self.is_complex)}
        d.update({f"channel:{k}": v for k, v in self.channels.items()})
        d.update({f"unit:{k}": np.array(u) for k, u in self.units.items()})
        path = os.fspath(path)
        fd, tmp = tempfile.mkstemp(dir=os.path.dirname(os.path.abspath(path)), suffix=".npz")
        os.close(fd)
        np.savez(tmp, **d)
        os.replace(tmp, path)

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


def _spectrum_np(x):
    w = np.hanning(len(x))
    s = np.fft.rfft((x - x.mean()) * w) * 2.0 / w.sum()
    return s


def _spectrum_jnp(x):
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
    - `measured`, `fitted` (:class:`MeasuredSpectrum` of the model at the optimum), `waviness`.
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

    def table(self) -> str:
        rows = []
        for u, v, s, ok in zip(self.unknowns, self.values, self.standard_errors, self.identifiable):
            if u.kind == "amplitude":
                val = f"{v * 1e6:10.5f} um +- {s * 1e6:.5f}" if ok else f"{v * 1e6:10.5f} um (not identifiable)"
            else:
                val = f"{np.degrees(v):10.3f} deg +- {np.degrees(s):.3f}" if ok else "not identifiable"
            rows.append(f"{u.name:45s} {val}")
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
        ax[0].set(xlabel="frequency (Hz)", ylabel=f"|{ch}|", title=f"channel {ch}")
        ax[0].legend(fontsize=8)
        ax[1].semilogy(self.loss_history)
        ax[1].set(xlabel="iteration", ylabel="loss")
        for a in ax:
            a.grid(alpha=0.3)
        fig.tight_layout()
        return fig


def _bands(model, template, unknowns, measured, half_width_bins):
    """Bins within +-`half_width_bins` of the lines of the unknowns' components."""
    comps = []
    for u in unknowns:
        comps.append((u.bearing, _LINE_COMPONENT[u.component], u.order))
    f = measured.frequencies
    df = measured.resolution
    mask = np.zeros(f.shape, bool)
    for k, comp, order in set(comps):
        sub = [None] * len(template)

        class _One:
            def components(self, c=comp, o=order):
                return [(c, o)]

        sub[k] = _One()
        for ln in candidate_lines(model, sub, harmonics=2, sidebands=0).lines:
            if ln.source == "shaft" or ln.frequency <= 2 * df or ln.frequency >= f[-1]:
                continue
            mask |= np.abs(f - ln.frequency) <= half_width_bins * df
    if not mask.any():
        raise ValueError("the unknown components produce no line inside the measured band")
    return mask


def identify(
    model: RotorModel,
    measured: MeasuredSpectrum,
    unknowns: list,
    template: tuple,
    initial=None,
    *,
    transient: float = 0.02,
    optimiser: str = "lbfgs",
    steps: int = 40,
    learning_rate: float = 0.05,
    starts: int = 1,
    seed: int = 0,
    band_bins: float = 2.0,
    broadband_weight: float = 1e-3,
    rtol: float = 1e-7,
    atol: float = 1e-9,
    tolerance: float = 1e-6,
    progress: bool = True,
) -> IdentificationResult:
    """Identify waviness amplitudes/phases from a measured spectrum.

    **Arguments:**
    - `model`: :class:`RotorModel` of the spindle (:func:`prepare`).
    - `measured`: :class:`MeasuredSpectrum` (magnitude or complex). Its grid fixes the record:
      duration ``1/df`` and sample rate ``n df``; the simulation runs `transient` seconds first.
    - `unknowns`: list of :class:`Unknown`.
    - `template`: waviness tuple (one :class:`Waviness` per bearing) holding the known values
      and the structure (orders) of the unknown ones.
    - `initial`: starting values (physical units), default the template's.
    - `optimiser`: ``"lbfgs"`` (optax L-BFGS with zoom line search; default) or ``"adam"``
      (optax Adam, exponentially decaying learning rate).
    - `starts`: number of starts; extra starts draw phases uniformly at random (multi-start,
      evaluated together with ``vmap`` in one compiled program).
    - `band_bins`: half-width of the bands around the unknowns' lines (bins).
    - `broadband_weight`: weight of the whole-spectrum term.
    - `progress`: print iteration, loss and parameters.

    **Returns:** :class:`IdentificationResult`.
    """
    t_start = time.perf_counter()
    if not unknowns:
        raise ValueError("unknowns: give at least one parameter to identify")
    names = list(measured.channels)
    mask = jnp.asarray(_bands(model, template, unknowns, measured, band_bins))
    meas = {k: jnp.asarray(measured.channels[k]) for k in names}
    scale = {k: float(np.max(np.abs(measured.channels[k])[np.asarray(mask)])) for k in names}
    is_amp = np.array([u.kind == "amplitude" for u in unknowns])
    x0 = _values(template, unknowns) if initial is None else np.asarray(initial, float)
    if np.any(x0[is_amp] <= 0):
        raise ValueError("initial amplitudes must be > 0 (amplitudes are fitted as logarithms)")
    n = measured.n_samples
    rate = measured.sample_rate
    floor = 1e-6

    def to_values(theta):
        return jnp.where(jnp.asarray(is_amp), jnp.exp(theta), theta)

    def model_spectra(theta, adjoint=None):
        w = _set(template, unknowns, to_values(theta))
        res = simulate(model, w, duration=n / rate, transient=transient, sample_rate=rate,
                       rtol=rtol, atol=atol, throw=False, adjoint=adjoint)
        ch = res.channels()
        return {k: _spectrum_jnp(ch[k]) for k in names}

    def residuals(theta, adjoint=None):
        return _residual_vector(model_spectra(theta, adjoint))

    def _residual_vector(s):
        out = []
        for k in names:
            m, sc = meas[k], scale[k]
            if measured.is_complex:
                r = (s[k] - m) / sc
                band = jnp.concatenate([jnp.real(r)[mask], jnp.imag(r)[mask]])
            else:
                band = jnp.log(jnp.abs(s[k]) / sc + floor) - jnp.log(jnp.abs(m) / sc + floor)
                band = band[mask]
            broad = jnp.sqrt(broadband_weight) * (jnp.abs(s[k]) - jnp.abs(m)) / sc
            out += [band, broad]
        return jnp.concatenate(out)

    def loss(theta):
        r = residuals(theta)
        return 0.5 * jnp.mean(r**2)

    theta0 = np.where(is_amp, np.log(np.maximum(x0, 1e-30)), x0)
    rng = np.random.default_rng(seed)
    thetas = [theta0]
    for _ in range(starts - 1):
        t = theta0.copy()
        t[~is_amp] = rng.uniform(0, 2 * np.pi, (~is_amp).sum())
        thetas.append(t)
    thetas = jnp.asarray(np.stack(thetas))

    if optimiser == "lbfgs":
        opt = optax.lbfgs()
    elif optimiser == "adam":
        opt = optax.adam(optax.exponential_decay(learning_rate, max(steps // 4, 1), 0.5))
    else:
        raise ValueError(f"optimiser must be 'lbfgs' or 'adam', got {optimiser!r}")

    value_and_grad = optax.value_and_grad_from_state(loss) if optimiser == "lbfgs" else jax.value_and_grad(loss)

    def step(theta, state):
        if optimiser == "lbfgs":
            v, g = value_and_grad(theta, state=state)
            upd, state = opt.update(g, state, theta, value=v, grad=g, value_fn=loss)
        else:
            v, g = value_and_grad(theta)
            upd, state = opt.update(g, state, theta)
        return optax.apply_updates(theta, upd), state, v

    # optax's L-BFGS mixes int32 and int64 counters, which strict dtype promotion refuses:
    # run the optimiser under standard promotion (our own code is strict-clean).
    with jax.numpy_dtype_promotion("standard"):
        return _optimise(**locals())


def _optimise(*, step, opt, thetas, steps, starts, progress, to_values, tolerance, loss,
              residuals, unknowns, measured, is_amp, model_spectra, template, t_start,
              _residual_vector, model, n, rate, transient, rtol, atol, names, **_):
    step_b = eqx.filter_jit(jax.vmap(step))
    states = jax.vmap(opt.init)(thetas)
    history = []
    evals = 0
    prev = None
    for it in range(steps):
        thetas, states, vals = step_b(thetas, states)
        vals = np.asarray(vals)
        evals += starts
        history.append(vals)
        if progress:
            best = int(np.argmin(vals))
            shown = ", ".join(f"{v:.4g}" for v in np.asarray(to_values(thetas[best])))
            print(f"  identify: iteration {it:3d}  loss {vals[best]:.4e}  parameters [{shown}]",
                  flush=True)
        if prev is not None and np.all(np.abs(prev - vals) <= tolerance * np.maximum(np.abs(vals), 1e-30)):
            break
        prev = vals
    final = np.asarray(jax.vmap(eqx.filter_jit(loss))(thetas))
    best = int(np.argmin(final))
    theta = thetas[best]
    history = np.array([h[best] for h in history] + [final[best]])

    # Gauss-Newton: H = J^T J of the residuals; sigma^2 from the residual at the optimum.
    r = np.asarray(eqx.filter_jit(residuals)(theta))
    # Forward mode for the few columns of J (Diffrax's ForwardMode adjoint). For every phase
    # unknown the log-amplitude of the same component is added as an extra column: a phase is
    # judged against what its own component's amplitude does to the data.
    twins = [Unknown(u.bearing, u.component, u.order, "amplitude", u.ball) for u in unknowns
             if u.kind == "phase"]
    ext = list(unknowns) + twins
    cur = np.asarray(to_values(theta))
    w_now = _set(template, unknowns, cur)
    tw_vals = _values(w_now, twins) if twins else np.zeros(0)
    theta_ext = jnp.concatenate([theta, jnp.log(jnp.maximum(jnp.asarray(tw_vals), 1e-30))])
    is_amp_ext = np.concatenate([is_amp, np.ones(len(twins), bool)])

    def residuals_ext(th):
        vals = jnp.where(jnp.asarray(is_amp_ext), jnp.exp(th), th)
        w = _set(template, ext, vals)
        res = simulate(model, w, duration=n / rate, transient=transient, sample_rate=rate,
                       rtol=rtol, atol=atol, throw=False, adjoint=diffrax.ForwardMode())
        ch = res.channels()
        sp = {k: _spectrum_jnp(ch[k]) for k in names}
        return _residual_vector(sp)

    jac_ext = np.asarray(eqx.filter_jit(jax.jacfwd(residuals_ext))(theta_ext))
    jac = jac_ext[:, : len(unknowns)]
    m, p = jac.shape
    dof = max(m - p, 1)
    sigma2 = float(r @ r) / dof
    h = jac.T @ jac
    col = np.sqrt(np.diag(h))
    notes, identifiable = [], np.ones(p, bool)
    # Sensitivity: RMS change of the (normalised) residuals per unit parameter (a log-amplitude
    # or a radian). A log-amplitude moves its band by ~O(0.1-1); below 1e-4 the data do not see
    # the parameter (e.g. an absolute phase in a magnitude spectrum).
    sens = col / np.sqrt(m)
    col_ext = np.sqrt(np.sum(jac_ext**2, axis=0))
    twin_of = {}
    for j, u in enumerate(unknowns):
        if u.kind == "phase":
            twin_of[j] = len(unknowns) + len(twin_of)
    for i, u in enumerate(unknowns):
        # A phase whose effect is below 1 % of its component's amplitude effect (per radian vs
        # per unit log-amplitude) is not identified by these data.
        weak = u.kind == "phase" and col_ext[i] < 1e-2 * col_ext[twin_of[i]]
        if sens[i] < 1e-4 or weak:
            identifiable[i] = False
            why = ("an absolute phase cannot be seen in a magnitude spectrum"
                   if u.kind == "phase" and not measured.is_complex else "the data do not depend on it")
            notes.append(f"{u.name}: not identifiable ({why})")
    idx = np.where(identifiable)[0]
    se_theta = np.full(p, np.nan)
    if idx.size:
        hs = h[np.ix_(idx, idx)]
        d = np.sqrt(np.diag(hs))
        corr = hs / np.outer(d, d)
        ev, evec = np.linalg.eigh(corr)
        if ev[0] < 1e-10 * ev[-1]:
            bad = idx[np.abs(evec[:, 0]) > 0.3]
            for i in bad:
                identifiable[i] = False
                notes.append(f"{unknowns[i].name}: not identifiable separately (produces the same "
                             "lines as " + ", ".join(unknowns[j].name for j in bad if j != i) + ")")
            idx = np.where(identifiable)[0]
            hs = h[np.ix_(idx, idx)]
        if idx.size:
            cov = sigma2 * np.linalg.inv(hs)
            se_theta[idx] = np.sqrt(np.diag(cov))
    values = np.asarray(to_values(theta))
    se = np.where(is_amp, values * se_theta, se_theta)
    se[~identifiable] = np.nan
    values = np.where(is_amp, values, np.mod(values + np.pi, 2 * np.pi) - np.pi)
    fitted = {k: np.asarray(v) for k, v in eqx.filter_jit(model_spectra)(theta).items()}
    if not measured.is_complex:
        fitted = {k: np.abs(v) for k, v in fitted.items()}
    return IdentificationResult(
        unknowns=list(unknowns), values=values, standard_errors=se, identifiable=identifiable,
        notes=notes, loss_history=history, loss=float(final[best]), starts=final,
        measured=measured, fitted=MeasuredSpectrum(measured.frequencies, fitted, measured.is_complex),
        waviness=_set(template, unknowns, to_values(theta)),
        wall_seconds=time.perf_counter() - t_start, evaluations=evals,
    )

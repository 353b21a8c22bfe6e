"""Spectra of simulated (or measured) signals, peak finding and labelling with the frequency
families of Tables 3-5, and plots in the style of the paper's Figs 5-11."""

from dataclasses import dataclass, field

import numpy as np

from ._frequencies import SpectralLine, principal_lines, sideband_lines

WINDOWS = ("hann", "flattop", "rect")


@dataclass(frozen=True)
class Spectrum:
    """Single-sided amplitude spectrum: `frequencies` (Hz), `amplitudes` (the signal's unit; a
    sinusoid of amplitude A reads A at its bin, window-corrected), `resolution` = 1/T (Hz),
    `window`, and the signal's `name` and `unit`."""

    frequencies: np.ndarray
    amplitudes: np.ndarray
    resolution: float
    window: str
    name: str = ""
    unit: str = ""

    def amplitude_at(self, frequency: float, bins: int = 1) -> float:
        """Largest amplitude within +-`bins` of `frequency`."""
        i = int(round(frequency / self.resolution))
        lo, hi = max(i - bins, 0), min(i + bins + 1, len(self.amplitudes))
        return float(np.max(self.amplitudes[lo:hi])) if hi > lo else 0.0


def _window(name, n):
    if name == "hann":
        return np.hanning(n)
    if name == "rect":
        return np.ones(n)
    if name == "flattop":
        k = np.arange(n) / (n - 1)
        a = [0.21557895, 0.41663158, 0.277263158, 0.083578947, 0.006947368]
        return sum((-1) ** i * a[i] * np.cos(2 * np.pi * i * k) for i in range(5))
    raise ValueError(f"window must be one of {WINDOWS}, got {name!r}")


def amplitude_spectrum(signal, dt: float, window: str = "hann", name: str = "", unit: str = "",
                       remove_mean: bool = True) -> Spectrum:
    """Single-sided amplitude spectrum of a uniformly sampled real signal.

    **Arguments:** `signal` shape ``(n,)``; `dt` sample interval (s); `window` ``"hann"``
    (default), ``"flattop"`` (accurate amplitudes between bins) or ``"rect"``; `remove_mean`
    subtracts the static part (the preload), which would otherwise leak into low bins.

    **Returns:** :class:`Spectrum` with resolution ``1/(n dt)``.
    """
    x = np.asarray(signal, float)
    if x.ndim != 1 or x.size < 4:
        raise ValueError(f"signal must be 1-D with at least 4 samples, got shape {x.shape}")
    if not np.all(np.isfinite(x)):
        raise ValueError("signal contains NaN or inf")
    if remove_mean:
        x = x - x.mean()
    w = _window(window, x.size)
    spec = np.fft.rfft(x * w)
    amp = np.abs(spec) / w.sum()
    amp[1:] *= 2.0
    if x.size % 2 == 0:
        amp[-1] /= 2.0
    f = np.fft.rfftfreq(x.size, dt)
    return Spectrum(f, amp, float(1.0 / (x.size * dt)), window, name, unit)


@dataclass(frozen=True)
class Peak:
    """A spectral peak: frequency (Hz), amplitude, level in dB re the strongest peak, and its
    label (the matched :class:`SpectralLine` or None for "unexplained")."""

    frequency: float
    amplitude: float
    level_db: float
    line: SpectralLine | None = None

    @property
    def label(self) -> str:
        return self.line.label if self.line is not None else "unexplained"


def find_peaks(spectrum: Spectrum, threshold_db: float = -60.0, fmin: float = 1.0,
               fmax: float | None = None, max_peaks: int = 40) -> list:
    """Local maxima above `threshold_db` (re the largest amplitude in range), strongest first."""
    f, a = spectrum.frequencies, spectrum.amplitudes
    sel = (f >= fmin) & (f <= (fmax if fmax is not None else f[-1]))
    if not np.any(sel):
        return []
    ref = np.max(a[sel])
    if ref <= 0:
        return []
    idx = np.where(sel[1:-1] & (a[1:-1] >= a[:-2]) & (a[1:-1] > a[2:]))[0] + 1
    lev = 20 * np.log10(np.maximum(a[idx], 1e-300) / ref)
    idx, lev = idx[lev >= threshold_db], lev[lev >= threshold_db]
    order = np.argsort(-a[idx])[:max_peaks]
    return [Peak(float(f[i]), float(a[i]), float(lv)) for i, lv in zip(idx[order], lev[order])]


@dataclass
class LineSet:
    """Candidate lines for labelling, built by :func:`candidate_lines`."""

    lines: list = field(default_factory=list)

    def nearest(self, frequency: float, tolerance: float):
        best, err = None, tolerance
        for ln in self.lines:
            d = abs(ln.frequency - frequency)
            # Forcing lines win over natural frequencies within the tolerance; then principal
            # lines, harmonics, sidebands at equal distance.
            if ln.source == "rotor":
                d = d + 0.5 * tolerance
            rank = (0 if ln.sideband == 0 else 1, ln.harmonic)
            if d < err - 1e-9 or (best is not None and abs(d - err) <= 1e-9 and rank < best[1]):
                best, err = (ln, rank), d
        return None if best is None else best[0]


@dataclass(frozen=True)
class LineContext:
    """What the frequency families need: `bearing`-like object with ``n_balls``, shaft, cage and
    ball spin frequencies (Hz), and the race frequencies."""

    n_balls: int
    shaft_frequency: float
    cage_frequency: float
    ball_spin_frequency: float
    inner_race_frequency: float
    outer_race_frequency: float

    @property
    def bearing(self):
        return self


def line_contexts(model) -> list:
    """One :class:`LineContext` per bearing of a :class:`~bearingjax.RotorModel`."""
    sp = model.spindle
    f = float(sp.speed) / (2 * np.pi)
    out = []
    for b, bm in zip(sp.bearings, model.bearings):
        out.append(LineContext(
            b.n_balls, f, float(bm.cage_speed) / (2 * np.pi), float(bm.spin_speed) / (2 * np.pi),
            f if sp.rotating == "inner" else 0.0, f if sp.rotating == "outer" else 0.0,
        ))
    return out


def candidate_lines(model, waviness, harmonics: int = 4, sidebands: int = 2,
                    natural_frequencies=None) -> LineSet:
    """All lines that Tables 3-5 predict for the given waviness of each bearing, the sidebands
    between every pair of components (within a bearing and across bearings, Section 3.3), the
    shaft frequency, and the rotor's natural frequencies (labelled ``"n:<mode>"``)."""
    ctxs = line_contexts(model)
    comps = []
    for k, w in enumerate(waviness or ()):
        if w is None:
            continue
        for comp, order in w.components():
            comps.append((k, comp, order))
    lines = []
    for k, comp, order in comps:
        for ln in principal_lines(ctxs[k], comp, order, harmonics):
            lines.append(SpectralLine(ln.frequency, ln.label, ln.direction,
                                      f"bearing {k}: {ln.source}", ln.harmonic, 0))
    for a in range(len(comps)):
        for b in range(a + 1, len(comps)):
            ka, ca, oa = comps[a]
            kb, cb, ob = comps[b]
            for ln in sideband_lines(ctxs[ka], (ca, oa), (cb, ob), sidebands, sidebands):
                lines.append(SpectralLine(ln.frequency, ln.label, ln.direction,
                                          f"bearings {ka},{kb}: {ln.source}", ln.harmonic, ln.sideband))
    lines.append(SpectralLine(ctxs[0].shaft_frequency, "f", "radial", "shaft", 1, 0))
    for mode in natural_frequencies or ():
        lines.append(SpectralLine(mode.frequency, f"n:{mode.name}", mode.kind, "rotor", 1, 0))
    return LineSet(lines)


def label_peaks(peaks: list, lines: LineSet, tolerance: float) -> list:
    """Attach to each peak the nearest candidate line within `tolerance` (Hz), else None."""
    return [Peak(p.frequency, p.amplitude, p.level_db, lines.nearest(p.frequency, tolerance))
            for p in peaks]


def labelled_peaks(spectrum: Spectrum, model, waviness, threshold_db: float = -60.0,
                   tolerance_bins: float = 1.5, **kw) -> list:
    """:func:`find_peaks` then :func:`label_peaks` against :func:`candidate_lines`."""
    lines = candidate_lines(model, waviness, **kw)
    # Skip the lowest bins, where the start-up transient leaks.
    peaks = find_peaks(spectrum, threshold_db, fmin=max(1.0, 2.5 * spectrum.resolution))
    return label_peaks(peaks, lines, tolerance_bins * spectrum.resolution)


def plot_spectrum(spectrum: Spectrum, peaks=None, ax=None, fmax: float = 5000.0, floor_db=-120.0,
                  annotate: int = 14, title: str | None = None):
    """Log-amplitude spectrum with labelled peaks, in the style of the paper's Figs 5-11.

    **Returns:** the matplotlib Axes.
    """
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(8, 3))
    f, a = spectrum.frequencies, spectrum.amplitudes
    sel = f <= fmax
    ref = max(np.max(a[sel][1:]), 1e-300)
    ax.semilogy(f[sel], np.maximum(a[sel], ref * 10 ** (floor_db / 20)), lw=0.7, color="k")
    for p in (peaks or [])[:annotate]:
        if p.frequency > fmax:
            continue
        ax.annotate(p.label, (p.frequency, p.amplitude), textcoords="offset points", xytext=(0, 4),
                    ha="center", fontsize=7, color="C3" if p.line is None else "C0")
    ax.set_xlim(0, fmax)
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel(f"amplitude{' (' + spectrum.unit + ')' if spectrum.unit else ''}")
    ax.set_title(title if title is not None else spectrum.name, fontsize=9)
    ax.grid(alpha=0.3, which="both")
    return ax


def peak_table(peaks: list) -> list:
    """Peaks as plain dicts (for JSON)."""
    return [{"frequency_hz": p.frequency, "amplitude": p.amplitude, "level_db": p.level_db,
             "label": p.label, "direction": p.line.direction if p.line else "",
             "source": p.line.source if p.line else ""} for p in peaks]

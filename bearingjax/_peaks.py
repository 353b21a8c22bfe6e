"""Peaks of a spectrum with their true amplitude and frequency, labelling with the frequency
families of Tables 3-5, and plots in the style of the paper's Figs 5-11."""

import dataclasses
from dataclasses import dataclass

import numpy as np

from ._frequencies import LineSet, SpectralLine, candidate_lines
from ._spectrum import Spectrum

# Largest scalloping loss of any window (rect: 3.92 dB): bin values of lines above a threshold
# are above the threshold less this.
_SCALLOP_DB = 4.0


@dataclass(frozen=True)
class Peak:
    """A spectral peak: the line's true `frequency` (Hz) and `amplitude` (interpolated with the
    window's kernel, see `fit_lines`), `level_db` re the strongest
    peak, its label (the matched [`bearingjax.SpectralLine`][] or None for "unexplained"), and the
    raw `bin_frequency` and `bin_amplitude` of the peak's bin."""

    frequency: float
    amplitude: float
    level_db: float
    line: SpectralLine | None = None
    bin_frequency: float | None = None
    bin_amplitude: float | None = None

    @property
    def label(self) -> str:
        return self.line.label if self.line is not None else "unexplained"


def find_peaks(
    spectrum: Spectrum,
    threshold_db: float = -60.0,
    fmin: float = 1.0,
    fmax: float | None = None,
    max_peaks: int = 40,
) -> list:
    """Lines of `spectrum` in `[fmin, fmax]`, strongest first, as [`bearingjax.Peak`][].

    A peak is a local maximum of the bin values (`a[k-1] <= a[k] > a[k+1]`); its true amplitude
    and frequency come from [`bearingjax.Spectrum.interpolate`][]. `level_db` is relative to the
    largest of the true peak amplitudes and the bin values in range; peaks below `threshold_db` are
    dropped, at most `max_peaks` kept.
    """
    f, a = spectrum.frequencies, spectrum.amplitudes
    sel = (f >= fmin) & (f <= (fmax if fmax is not None else f[-1]))
    if not np.any(sel):
        return []
    raw_ref = np.max(a[sel])
    if raw_ref <= 0:
        return []
    idx = np.where(sel[1:-1] & (a[1:-1] >= a[:-2]) & (a[1:-1] > a[2:]))[0] + 1
    idx = idx[a[idx] >= raw_ref * 10 ** ((threshold_db - _SCALLOP_DB) / 20)]
    if idx.size == 0:
        return []
    freq, amp = spectrum.interpolate(idx)
    ref = max(raw_ref, float(np.max(amp)))
    lev = 20 * np.log10(np.maximum(amp, 1e-300) / ref)
    keep = lev >= threshold_db
    idx, freq, amp, lev = idx[keep], freq[keep], amp[keep], lev[keep]
    order = np.argsort(-amp, kind="stable")[:max_peaks]
    return [
        Peak(float(freq[i]), float(amp[i]), float(lev[i]), None, float(f[idx[i]]), float(a[idx[i]]))
        for i in order
    ]


def label_peaks(peaks: list, lines: LineSet, tolerance: float) -> list:
    """Attach to each peak the nearest candidate line within `tolerance` (Hz) of its (true)
    frequency, else None (`LineSet.nearest` gives the precedence rules)."""
    return [dataclasses.replace(p, line=lines.nearest(p.frequency, tolerance)) for p in peaks]


def labelled_peaks(
    spectrum: Spectrum,
    model,
    waviness,
    threshold_db: float = -60.0,
    tolerance_bins: float = 1.5,
    **kw,
) -> list:
    """[`bearingjax.find_peaks`][] then [`bearingjax.label_peaks`][] against
    [`bearingjax.candidate_lines`][]."""
    lines = candidate_lines(model, waviness, **kw)
    # Skip the lowest bins, where the start-up transient leaks.
    peaks = find_peaks(spectrum, threshold_db, fmin=max(1.0, 2.5 * spectrum.resolution))
    return label_peaks(peaks, lines, tolerance_bins * spectrum.resolution)


def plot_spectrum(
    spectrum: Spectrum,
    peaks=None,
    ax=None,
    fmax: float = 5000.0,
    floor_db=-120.0,
    annotate: int = 14,
    title: str | None = None,
):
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
        ax.annotate(
            p.label,
            (p.frequency, p.amplitude),
            textcoords="offset points",
            xytext=(0, 4),
            ha="center",
            fontsize=7,
            color="C3" if p.line is None else "C0",
        )
    ax.set_xlim(0, fmax)
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel(f"amplitude{' (' + spectrum.unit + ')' if spectrum.unit else ''}")
    ax.set_title(title if title is not None else spectrum.name, fontsize=9)
    ax.grid(alpha=0.3, which="both")
    return ax


def peak_table(peaks: list) -> list:
    """Peaks as plain dicts (for JSON): true frequency and amplitude, level, label, and the raw
    bin frequency and amplitude."""
    return [
        {
            "frequency_hz": p.frequency,
            "amplitude": p.amplitude,
            "level_db": p.level_db,
            "label": p.label,
            "direction": p.line.direction if p.line else "",
            "source": p.line.source if p.line else "",
            "bin_frequency_hz": p.bin_frequency,
            "bin_amplitude": p.bin_amplitude,
        }
        for p in peaks
    ]

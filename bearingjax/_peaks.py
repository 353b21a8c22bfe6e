"""Peaks of a spectrum with their true amplitude and frequency, labelling with the frequency
families of Tables 3-5, and plots in the style of the paper's Figs 5-11."""

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from ._frequencies import SpectralLine, principal_lines, sideband_lines
from ._spectrum import Spectrum

# Largest scalloping loss of any window (rect: 3.92 dB): bin values of lines above a threshold
# are above the threshold less this.
_SCALLOP_DB = 4.0


@dataclass(frozen=True)
class Peak:
    """A spectral peak: the line's true `frequency` (Hz) and `amplitude` (interpolated with the
    window's kernel, see :func:`~bearingjax._spectrum.fit_lines`), `level_db` re the strongest
    peak, its label (the matched :class:`SpectralLine` or None for "unexplained"), and the raw
    `bin_frequency` and `bin_amplitude` of the peak's bin."""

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
    """Lines of `spectrum` in ``[fmin, fmax]``, strongest first, as :class:`Peak`.

    A peak is a local maximum of the bin values (``a[k-1] <= a[k] > a[k+1]``); its true amplitude
    and frequency come from :meth:`Spectrum.interpolate`. `level_db` is relative to the largest
    of the true peak amplitudes and the bin values in range; peaks below `threshold_db` are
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


@dataclass
class LineSet:
    """Candidate lines for labelling, built by :func:`candidate_lines`."""

    lines: list = field(default_factory=list)

    def nearest(self, frequency: float, tolerance: float):
        """The line nearest `frequency` (Hz) within `tolerance` (Hz), or None. A natural
        frequency (``source == "rotor"``) counts as ``tolerance / 2`` farther than it is, so a
        forcing line within half the tolerance of it wins; at equal distance a principal line
        wins over a harmonic (lower harmonic first), and both over a sideband."""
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
        out.append(
            LineContext(
                b.n_balls,
                f,
                float(bm.cage_speed) / (2 * np.pi),
                float(bm.spin_speed) / (2 * np.pi),
                f if sp.rotating == "inner" else 0.0,
                f if sp.rotating == "outer" else 0.0,
            )
        )
    return out


def candidate_lines(
    model, waviness, harmonics: int = 4, sidebands: int = 2, natural_frequencies=None
) -> LineSet:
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
            lines.append(
                SpectralLine(
                    ln.frequency,
                    ln.label,
                    ln.direction,
                    f"bearing {k}: {ln.source}",
                    ln.harmonic,
                    0,
                )
            )
    for a in range(len(comps)):
        for b in range(a + 1, len(comps)):
            ka, ca, oa = comps[a]
            kb, cb, ob = comps[b]
            for ln in sideband_lines(ctxs[ka], (ca, oa), (cb, ob), sidebands, sidebands):
                lines.append(
                    SpectralLine(
                        ln.frequency,
                        ln.label,
                        ln.direction,
                        f"bearings {ka},{kb}: {ln.source}",
                        ln.harmonic,
                        ln.sideband,
                    )
                )
    lines.append(SpectralLine(ctxs[0].shaft_frequency, "f", "radial", "shaft", 1, 0))
    for mode in natural_frequencies or ():
        lines.append(SpectralLine(mode.frequency, f"n:{mode.name}", mode.kind, "rotor", 1, 0))
    return LineSet(lines)


def label_peaks(peaks: list, lines: LineSet, tolerance: float) -> list:
    """Attach to each peak the nearest candidate line within `tolerance` (Hz) of its (true)
    frequency, else None (:meth:`LineSet.nearest` gives the precedence rules)."""
    return [dataclasses.replace(p, line=lines.nearest(p.frequency, tolerance)) for p in peaks]


def labelled_peaks(
    spectrum: Spectrum,
    model,
    waviness,
    threshold_db: float = -60.0,
    tolerance_bins: float = 1.5,
    **kw,
) -> list:
    """:func:`find_peaks` then :func:`label_peaks` against :func:`candidate_lines`."""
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

"""The lines of one channel of a [`bearingjax.LinearResponse`][] as a table: the lines above a
level ([`bearingjax.ChannelLine`][], `LinearResponse.line_table`) and what the table leaves out
([`bearingjax.LineRemainder`][], `LinearResponse.remainder`).

Lines at one frequency (within `tolerance` Hz) are one line: their complex amplitudes add. The
static (0 Hz) line is the channel's mean shift and is in neither, unless asked for. The
remainder is what the response holds below the table's level; the orders the response omits
(`LinearResponse.omits`; the spectral engine's estimate of the next one is its `residual`)
are in neither.
"""

from dataclasses import dataclass

import numpy as np

from ._frequencies import SpectralLine


@dataclass(frozen=True)
class ChannelLine:
    """One line of one channel: `frequency` (Hz), complex one-sided `amplitude` (the signal's
    unit; the signal is `Re(amplitude e^{i 2 pi frequency t})`), the [`bearingjax.SpectralLine`][]
    `line` that contributes most, and all `contributions` `(SpectralLine, complex)` that share
    the frequency (added as complex numbers)."""

    frequency: float
    amplitude: complex
    line: SpectralLine
    contributions: tuple = ()

    @property
    def label(self) -> str:
        return self.line.label

    @property
    def order(self) -> int:
        """The line's order in the waviness: 1 (Table 3, where `line.harmonic` is the
        harmonic index `i` of `l + m = i Z`) or 2 (a sum, difference or harmonic line of the
        spectral engine, whose `line.direction` is `"mixed"`)."""
        return 2 if self.line.direction == "mixed" else 1


@dataclass(frozen=True)
class LineRemainder:
    """What a channel's line table at `threshold` leaves out (`LinearResponse.remainder`):

    - `count`: the lines below `threshold` times the strongest (merged by frequency, 0 Hz
      left out);
    - `amplitude_sum` (the channel's unit): the sum of their amplitudes, a bound on their
      sum's peak: at no instant do the lines left out add up to more;
    - `rms`: their RMS, `sqrt(sum |A|^2 / 2)` (their powers added: exact over a long record);
    - `largest`: the largest amplitude left out; `reference`: the strongest line's;
    - `threshold`: the table's level, relative to `reference`.
    """

    count: int
    amplitude_sum: float
    rms: float
    largest: float
    reference: float
    threshold: float

    @property
    def relative(self) -> float:
        """`amplitude_sum / reference`: the bound relative to the strongest line."""
        return self.amplitude_sum / self.reference if self.reference > 0 else 0.0


def _grouped(res, channel: str, tolerance: float, include_static: bool) -> list:
    """Every line of `channel` as `ChannelLine`, in order of frequency."""
    if res.frequencies.ndim != 1:
        raise ValueError("a line table needs one response (not a vmapped batch)")
    f = np.asarray(res.frequencies)
    a = np.asarray(res.channels()[channel])
    groups: list = []
    for i in np.argsort(f, kind="stable"):
        if groups and abs(f[i] - groups[-1][0]) <= tolerance:
            groups[-1][1].append(i)
        else:
            groups.append([f[i], [i]])
    out = []
    for f0, idx in groups:
        if f0 <= tolerance and not include_static:
            continue
        total = complex(np.sum(a[idx]))
        contrib = tuple((res._spectral_line(i), complex(a[i])) for i in idx)
        best = max(contrib, key=lambda c: abs(c[1]))[0]
        out.append(ChannelLine(float(np.mean(f[idx])), total, best, contrib))
    return out


def line_table(res, channel, threshold=1e-9, tolerance=1e-6, include_static=False) -> list:
    """`LinearResponse.line_table`: the lines above `threshold` times the strongest, strongest
    first."""
    out = _grouped(res, channel, tolerance, include_static)
    if not out:
        return out
    ref = max(abs(ln.amplitude) for ln in out)
    out = [ln for ln in out if abs(ln.amplitude) > threshold * ref]
    return sorted(out, key=lambda ln: -abs(ln.amplitude))


def line_remainder(res, channel, threshold=1e-3, tolerance=1e-6) -> LineRemainder:
    """`LinearResponse.remainder`: the lines `line_table(channel, threshold)` leaves out."""
    if not threshold >= 0:
        raise ValueError(f"threshold = {threshold!r} must be >= 0 (relative to the strongest)")
    amps = np.abs([ln.amplitude for ln in _grouped(res, channel, tolerance, False)])
    ref = float(np.max(amps)) if amps.size else 0.0
    low = amps[amps <= threshold * ref]
    return LineRemainder(
        count=int(low.size),
        amplitude_sum=float(np.sum(low)),
        rms=float(np.sqrt(0.5 * np.sum(low**2))),
        largest=float(np.max(low, initial=0.0)),
        reference=ref,
        threshold=float(threshold),
    )

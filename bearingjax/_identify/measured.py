"""Measured spectra and their files: what identification compares the model with.

A [`bearingjax.MeasuredSpectrum`][] is a single-sided spectrum on a uniform grid `k df` with its
sample rate, which fixes the record the model is simulated for (`n = sample_rate / df`
samples). The sample rate is data: it comes from the signals (`from_signals`), from a
file's metadata, or from the caller; it is never guessed from the last bin (an analyser export
that stops below Nyquist would otherwise be modelled at the wrong rate).
"""

import io
from dataclasses import dataclass, field, replace

import jax.numpy as jnp
import numpy as np

from .._io import atomic_write_bytes
from .._spectrum import spectrum_core


# --- the identification's spectrum function -----------------------------------------------
# ONE definition for measured signals (from_signals) and for the model (misfit.py), so both are
# compared like for like. It is private on purpose: switch it to the shared jnp spectrum core
# of _spectrum.py once that lands (same window, mean removal and 2/sum(w) scaling).
def _spectrum_jnp(x):
    """Single-sided complex spectrum (Hann, mean removed, a sinusoid of amplitude A reads A):
    the library's one spectrum definition, [`bearingjax.internal.spectrum_core`][]."""
    return spectrum_core(x, "hann", remove_mean=True)


def _check_rate(sample_rate, where: str):
    if sample_rate is None:
        return None
    fs = float(sample_rate)
    if not np.isfinite(fs) or fs <= 0:
        raise ValueError(
            f"{where}: sample_rate must be a finite number > 0 Hz, got {sample_rate!r}"
        )
    return fs


@dataclass(frozen=True)
class MeasuredSpectrum:
    """A measured single-sided spectrum on a uniform grid `k df` (k = 0..n-1), one array per
    channel (channel names as in [`bearingjax.SimulationResult.channels`][], e.g. `"Fz[0]"`, `"x"`).

    - `is_complex`: complex values are order-tracked (phases referenced to the first sample).
    - `units`: `{channel: unit}` (checked by the loaders' `units=`).
    - `sample_rate`: of the time record the spectrum was computed from (Hz); the record has
      `sample_rate / df` samples. The grid may stop below Nyquist (an analyser's export).
      None when unknown: [`bearingjax.identify`][] then needs its `sample_rate=`.
    - `averages`, `hop`: a Welch (RMS-averaged) magnitude spectrum of a long record: the
      square root of the mean `|X|^2` of `averages` Hann segments of `sample_rate / df`
      samples each, starting `hop` samples apart ([`bearingjax.MeasuredSpectrum.from_signals`][]
      with `segment=`; an analyser's "RMS averaging"). 1 and None for one record.
    """

    frequencies: np.ndarray
    channels: dict
    is_complex: bool
    units: dict = field(default_factory=dict)
    sample_rate: float | None = None
    averages: int = 1
    hop: int | None = None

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
        fs = _check_rate(self.sample_rate, "MeasuredSpectrum")
        if fs is not None:
            object.__setattr__(self, "sample_rate", fs)
            _record_length(fs, float(df), f[-1], "MeasuredSpectrum")
        k = self.averages
        if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 1:
            raise ValueError(f"MeasuredSpectrum: averages must be an integer >= 1, got {k!r}")
        object.__setattr__(self, "averages", int(k))
        if k == 1:
            object.__setattr__(self, "hop", None)
        else:
            if self.is_complex:
                raise ValueError(
                    "MeasuredSpectrum: an averaged (Welch) spectrum is a magnitude spectrum "
                    "(is_complex=False); the phases of the segments are not averaged"
                )
            h = self.hop
            if isinstance(h, bool) or not isinstance(h, (int, np.integer)) or h < 1:
                raise ValueError(
                    f"MeasuredSpectrum: hop (samples between segments) must be an integer "
                    f">= 1 when averages > 1, got {h!r}"
                )
            object.__setattr__(self, "hop", int(h))

    @property
    def welch(self) -> tuple | None:
        """`(averages, hop)` of a Welch spectrum, None for one record."""
        return None if self.averages == 1 else (self.averages, self.hop)

    @property
    def resolution(self) -> float:
        return float(self.frequencies[1] - self.frequencies[0])

    @property
    def n_samples(self) -> int:
        """Samples of the time record: `sample_rate / df` (needs `sample_rate`)."""
        return self.record(None)[1]

    def record(self, sample_rate=None) -> tuple:
        """`(sample_rate, n_samples)` of the time record: `sample_rate` (Hz) given here, or
        the spectrum's own; refuses two different ones, or none."""
        given = _check_rate(sample_rate, "sample_rate")
        own = self.sample_rate
        if given is not None and own is not None and abs(given - own) > 1e-9 * own:
            raise ValueError(
                f"sample_rate={given:g} Hz contradicts the spectrum's own sample_rate={own:g} Hz"
            )
        fs = given if given is not None else own
        if fs is None:
            raise ValueError(
                "the sample rate of the measured spectrum is unknown: give it (e.g. "
                "MeasuredSpectrum(..., sample_rate=10_000), load_csv(path, sample_rate=...), or "
                "identify(..., sample_rate=...)); it is not taken from the last bin, since an "
                "analyser's export may stop below Nyquist"
            )
        return fs, _record_length(fs, self.resolution, float(self.frequencies[-1]), "sample_rate")

    def magnitude(self) -> "MeasuredSpectrum":
        """The same spectrum without phases."""
        return replace(
            self, channels={k: np.abs(v) for k, v in self.channels.items()}, is_complex=False
        )

    @classmethod
    def from_signals(
        cls,
        signals: dict,
        sample_rate: float,
        is_complex: bool | None = None,
        units=None,
        *,
        segment: int | None = None,
        overlap: float = 0.5,
    ) -> "MeasuredSpectrum":
        """From time signals (dict of equal-length 1-D arrays) sampled at `sample_rate` (Hz).

        One spectrum of the whole record (complex, phases referenced to the first sample,
        unless `is_complex=False`), or with `segment` (samples, even) a Welch spectrum: the
        RMS average of the Hann spectra of the segments, `overlap` (0 to 0.9, default 0.5) of a
        segment apart (a magnitude spectrum, on the segment's grid; samples after the last
        whole segment are not used). For records of seconds: the model then works on the
        segment's grid ([`bearingjax.identify`][]: the Gamma likelihood of the averaged
        power)."""
        fs = _check_rate(sample_rate, "from_signals")
        if fs is None:
            raise ValueError("from_signals: sample_rate (Hz) is required")
        lens = {len(np.asarray(v)) for v in signals.values()}
        if len(lens) != 1:
            raise ValueError(f"all signals must have the same length, got {sorted(lens)}")
        n = lens.pop()
        if segment is None:
            if n % 2:
                raise ValueError(f"signals need an even number of samples, got {n}")
            is_complex = True if is_complex is None else bool(is_complex)
            f = np.fft.rfftfreq(n, 1.0 / fs)
            ch = {
                k: np.asarray(_spectrum_jnp(jnp.asarray(np.asarray(v, float))))
                for k, v in signals.items()
            }
            if not is_complex:
                ch = {k: np.abs(v) for k, v in ch.items()}
            return cls(f, ch, is_complex, dict(units or {}), fs)
        from .welch import welch_core, welch_layout

        if is_complex:
            raise ValueError("from_signals: a Welch spectrum (segment=) has no phases; "
                             "pass is_complex=False or leave it out")  # fmt: skip
        seg, hop, k = welch_layout(n, segment, overlap)
        f = np.fft.rfftfreq(seg, 1.0 / fs)
        ch = {
            key: np.asarray(welch_core(jnp.asarray(np.asarray(v, float)), seg, hop, k))
            for key, v in signals.items()
        }
        return cls(f, ch, False, dict(units or {}), fs, k, hop)

    def save_npz(self, path):
        """Write atomically to an `.npz` file (read back by
        [`bearingjax.MeasuredSpectrum.load_npz`][])."""
        d = {"frequencies": self.frequencies, "is_complex": np.array(self.is_complex)}
        if self.sample_rate is not None:
            d["sample_rate"] = np.array(self.sample_rate)
        if self.welch:
            d["averages"], d["hop"] = np.array(self.averages), np.array(self.hop)
        d.update({f"channel:{k}": v for k, v in self.channels.items()})
        d.update({f"unit:{k}": np.array(u) for k, u in self.units.items()})
        buf = io.BytesIO()
        np.savez(buf, **d)
        return atomic_write_bytes(path, buf.getvalue())

    def save_csv(self, path):
        """Write atomically to a CSV file (read back by [`bearingjax.MeasuredSpectrum.load_csv`][]):
        metadata lines `# sample_rate_hz=<fs>` and `# unit:<chan>=<unit>`, then a header
        `frequency_hz,<chan>[,<chan>_imag]...`, one row per frequency."""
        cols, names = [np.asarray(self.frequencies, float)], ["frequency_hz"]
        for k, v in self.channels.items():
            v = np.asarray(v)
            cols.append(np.real(v).astype(float))
            names.append(k)
            if self.is_complex:
                cols.append(np.imag(v).astype(float))
                names.append(f"{k}_imag")
        meta = [f"# unit:{k}={u}" for k, u in self.units.items()]
        if self.welch:
            meta[:0] = [f"# averages={self.averages}", f"# hop_samples={self.hop}"]
        if self.sample_rate is not None:
            meta.insert(0, f"# sample_rate_hz={self.sample_rate!r}")
        buf = io.StringIO()
        np.savetxt(
            buf,
            np.column_stack(cols),
            delimiter=",",
            header="\n".join(meta + [",".join(names)]),
            comments="",
            fmt="%.17g",
        )
        return atomic_write_bytes(path, buf.getvalue().encode())

    @classmethod
    def load_npz(cls, path, channels=None, units=None, sample_rate=None) -> "MeasuredSpectrum":
        """Read an `.npz` written by [`bearingjax.MeasuredSpectrum.save_npz`][] (keys `frequencies`,
        `is_complex`, `channel:<name>`, `unit:<name>`, `sample_rate`). `sample_rate` (Hz) is
        required when the file has none."""
        z = np.load(path)
        if "frequencies" not in z:
            raise ValueError(f"{path}: no 'frequencies' array")
        ch = {k[8:]: z[k] for k in z.files if k.startswith("channel:")}
        u = {k[5:]: str(z[k]) for k in z.files if k.startswith("unit:")}
        fs = float(z["sample_rate"]) if "sample_rate" in z.files else None
        welch = (int(z["averages"]), int(z["hop"])) if "averages" in z.files else None
        return cls._select(
            np.asarray(z["frequencies"]),
            ch,
            bool(z["is_complex"]),
            u,
            channels,
            units,
            path,
            fs,
            sample_rate,
            "key 'sample_rate'",
            welch,
        )

    @classmethod
    def load_csv(cls, path, channels=None, units=None, sample_rate=None) -> "MeasuredSpectrum":
        """Read a CSV: optional metadata lines `# key=value` (`sample_rate_hz`,
        `unit:<chan>`), then a header `frequency_hz,<chan>[,<chan>_imag]...`; a channel with
        a `_imag` column is complex (real part in `<chan>`). `sample_rate` (Hz) is required
        when the file has no `sample_rate_hz` line."""
        meta, skip = {}, 0
        with open(path) as fh:
            for line in fh:
                skip += 1
                if not line.startswith("#"):
                    header = [h.strip() for h in line.strip().split(",")]
                    break
                key, _, value = line[1:].strip().partition("=")
                meta[key.strip()] = value.strip()
            else:
                raise ValueError(f"{path}: no header line")
        data = np.loadtxt(path, delimiter=",", skiprows=skip, ndmin=2)
        if data.shape[1] != len(header):
            raise ValueError(f"{path}: {data.shape[1]} columns but {len(header)} header names")
        if header[0] != "frequency_hz":
            raise ValueError(f"{path}: first column must be 'frequency_hz', got {header[0]!r}")
        cols = dict(zip(header, data.T))
        names = [h for h in header[1:] if not h.endswith("_imag")]
        is_complex = any(f"{n}_imag" in cols for n in names)
        ch = {
            n: cols[n] + 1j * cols[f"{n}_imag"] if f"{n}_imag" in cols else cols[n] for n in names
        }
        u = {k[5:]: v for k, v in meta.items() if k.startswith("unit:")}
        fs = float(meta["sample_rate_hz"]) if "sample_rate_hz" in meta else None
        welch = (int(meta["averages"]), int(meta["hop_samples"])) if "averages" in meta else None
        return cls._select(
            cols["frequency_hz"],
            ch,
            is_complex,
            u,
            channels,
            units,
            path,
            fs,
            sample_rate,
            "line '# sample_rate_hz=...'",
            welch,
        )

    @classmethod
    def _select(cls, f, ch, is_complex, u, channels, units, path, fs_file, fs_arg, key, welch):
        if channels is not None:
            missing = [c for c in channels if c not in ch]
            if missing:
                raise ValueError(f"{path}: missing channels {missing}; has {sorted(ch)}")
            ch = {c: ch[c] for c in channels}
        if units:
            for k, want in units.items():
                if k in u and u[k] != want:
                    raise ValueError(f"{path}: channel {k!r} is in {u[k]!r}, expected {want!r}")
        fs_arg = _check_rate(fs_arg, "sample_rate")
        if fs_file is None and fs_arg is None:
            raise ValueError(
                f"{path}: no sample rate in the file (its {key}); pass "
                "sample_rate=<Hz> of the time record the spectrum came from"
            )
        if fs_file is not None and fs_arg is not None and abs(fs_file - fs_arg) > 1e-9 * fs_file:
            raise ValueError(
                f"{path}: sample_rate={fs_arg:g} Hz contradicts the file's {fs_file:g} Hz"
            )
        k, hop = welch or (1, None)
        fs = fs_file if fs_arg is None else fs_arg
        return cls(np.asarray(f, float), ch, is_complex, u, fs, k, hop)


def _record_length(fs: float, df: float, f_last: float, where: str) -> int:
    """Samples `n = fs / df` of the record; refuses a rate that is not a whole number of bins
    or that puts the grid's last bin above Nyquist."""
    n = fs / df
    if abs(n - round(n)) > 1e-6 * n:
        raise ValueError(
            f"{where}: sample_rate {fs:g} Hz is not a whole number of {df:g} Hz "
            f"bins ({n:.6g}); the record has sample_rate / df samples"
        )
    if f_last > fs / 2 * (1 + 1e-9):
        raise ValueError(
            f"{where}: the grid reaches {f_last:g} Hz, above Nyquist "
            f"({fs / 2:g} Hz) of sample_rate {fs:g} Hz"
        )
    return int(round(n))

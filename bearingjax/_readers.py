"""Measured data from the files vibration acquisition systems write: Universal File Format 58
(pyuff), WAV, CSV/NPZ and TDMS (npTDMS), mapped explicitly onto the model's channels.

**What a measured channel is compared with.** The model's channels (see
[`bearingjax.SimulationResult.channels`][]) are the rotor displacements `x, y, z` (m) and tilts
`theta_x, theta_y` (rad) at the mass centre, and the loads of bearing `k` on the rotor
`Fx[k] ... My[k]` (N, N m). An accelerometer measures acceleration, not a bearing force: map it
onto `x`/`y`/`z` with `quantity="acceleration"` and it is integrated twice (in the
frequency domain, divided by `(i w)^2`, with a high-pass below `highpass_hz`) into the model's
quantity, displacement. A force sensor maps onto `F*[k]`. Velocities, displacements and
accelerations of the model's rotor channels are available from a simulation with
[`bearingjax.rotor_signal`][], to compare in the measured quantity instead.

Readers return [`bearingjax.MeasuredSignals`][] (signals in the model's quantity and SI unit, and
the sample rate), whose [`bearingjax.MeasuredSignals.spectrum`][] feeds [`bearingjax.identify`][].
Wrong or missing sample rates, missing channels, clipped data (runs of samples at the end of the
range) and NaN data are refused with the file and channel named.
"""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ._channels import parse_station, station_signal
from ._optional import optional_import

QUANTITIES = ("displacement", "velocity", "acceleration", "force", "moment", "angle")
# unit -> (quantity, factor to SI)
UNITS = {
    "m": ("displacement", 1.0),
    "mm": ("displacement", 1e-3),
    "um": ("displacement", 1e-6),
    "m/s": ("velocity", 1.0),
    "mm/s": ("velocity", 1e-3),
    "um/s": ("velocity", 1e-6),
    "m/s^2": ("acceleration", 1.0),
    "mm/s^2": ("acceleration", 1e-3),
    "g": ("acceleration", 9.80665),
    "N": ("force", 1.0),
    "kN": ("force", 1e3),
    "N m": ("moment", 1.0),
    "N*m": ("moment", 1.0),
    "Nm": ("moment", 1.0),
    "rad": ("angle", 1.0),
    "mrad": ("angle", 1e-3),
    "urad": ("angle", 1e-6),
}
_SI = {
    "displacement": "m",
    "velocity": "m/s",
    "acceleration": "m/s^2",
    "force": "N",
    "moment": "N m",
    "angle": "rad",
}
# UFF dataset 58 "specific data type" codes of the ordinate
_UFF_TYPES = {8: "displacement", 11: "velocity", 12: "acceleration", 9: "force", 13: "force"}
_ORDER = {"displacement": 0, "velocity": 1, "acceleration": 2}


def model_quantity(channel: str) -> str:
    """The quantity of a model channel: `x, y, z` displacement, `theta_x, theta_y` angle,
    `F*[k]` force, `M*[k]` moment; a rotor station `x@<m>` displacement."""
    if channel in ("x", "y", "z") or parse_station(channel) is not None:
        return "displacement"
    if channel in ("theta_x", "theta_y"):
        return "angle"
    if channel[:2] in ("Fx", "Fy", "Fz") and channel[2:3] == "[":
        return "force"
    if channel[:2] in ("Mx", "My") and channel[2:3] == "[":
        return "moment"
    raise ValueError(
        f"{channel!r} is not a model channel (x, y, z, theta_x, theta_y, "
        "Fx[k], Fy[k], Fz[k], Mx[k], My[k], or a rotor station x@<m>, y@<m>, z@<m>)"
    )


@dataclass(frozen=True)
class ChannelMap:
    """How one file channel becomes one model channel.

    - `model`: the model channel, e.g. `"x"` or `"Fz[0]"`.
    - `quantity`: what the file holds (`"acceleration"`, `"velocity"`, `"displacement"`,
      `"force"`, ...); default: from `unit`, else the file's own (UFF), else the model's.
    - `unit`: unit of the file values after `calibration` (e.g. `"g"`, `"mm/s"`, `"N"`);
      default SI.
    - `calibration`: factor from file values to `unit` (e.g. sensitivity 1/(V per g) for a
      voltage recording, or full-scale value of a normalised WAV).
    """

    model: str
    quantity: str | None = None
    unit: str | None = None
    calibration: float = 1.0

    def __post_init__(self):
        mq = model_quantity(self.model)
        if self.unit is not None and self.unit not in UNITS:
            raise ValueError(f"unit {self.unit!r} is not one of {', '.join(UNITS)}")
        if self.quantity is not None and self.quantity not in QUANTITIES:
            raise ValueError(f"quantity {self.quantity!r} is not one of {QUANTITIES}")
        if self.unit is not None and self.quantity is not None:
            if UNITS[self.unit][0] != self.quantity:
                raise ValueError(
                    f"unit {self.unit!r} is a {UNITS[self.unit][0]}, not a {self.quantity}"
                )
        q = self.quantity or (UNITS[self.unit][0] if self.unit else None)
        if q is not None and q != mq and not (q in _ORDER and mq in _ORDER):
            raise ValueError(
                f"a measured {q} cannot be compared with model channel {self.model!r} (a {mq})"
            )
        if not (
            isinstance(self.calibration, (int, float))
            and math.isfinite(self.calibration)
            and self.calibration != 0
        ):
            raise ValueError(f"calibration = {self.calibration!r} must be a finite non-zero number")


@dataclass
class MeasuredSignals:
    """Measured time signals in the model's channels, quantities and SI units.

    - `signals`: model channel -> 1-D float array; `sample_rate` (Hz); `units` (SI unit per
      channel); `source` (file); `notes` (conversions applied).
    """

    signals: dict
    sample_rate: float
    units: dict = field(default_factory=dict)
    source: str = ""
    notes: list = field(default_factory=list)

    def spectrum(self, is_complex: bool = False, segment_s=None, overlap: float = 0.5):
        """[`bearingjax.MeasuredSpectrum`][] of the signals (magnitude unless the signals
        are order-tracked: phases referenced to the first sample); with `segment_s` (s) a
        Welch spectrum of segments of that length (rounded to an even number of samples),
        `overlap` apart: for records of seconds."""
        from ._identify.measured import MeasuredSpectrum

        n = min(len(v) for v in self.signals.values())
        sig = {k: np.asarray(v)[: n - n % 2] for k, v in self.signals.items()}
        if segment_s is None:
            return MeasuredSpectrum.from_signals(
                sig, sample_rate=self.sample_rate, is_complex=is_complex, units=self.units
            )
        if not (isinstance(segment_s, (int, float)) and segment_s > 0):
            raise ValueError(f"segment_s must be a duration > 0 s, got {segment_s!r}")
        seg = 2 * int(round(0.5 * segment_s * self.sample_rate))
        return MeasuredSpectrum.from_signals(sig, self.sample_rate, False, self.units,
                                             segment=seg, overlap=overlap)  # fmt: skip


# ---- conversions --------------------------------------------------------------------------------


def convert_quantity(
    signal,
    sample_rate: float,
    from_quantity: str,
    to_quantity: str,
    highpass_hz: float | None = None,
):
    """Displacement, velocity and acceleration into each other, in the frequency domain:
    integrate by dividing by `i w` (differentiate by multiplying), with every bin below
    `highpass_hz` set to zero (needed when integrating: default `10 df` or 1 Hz, whichever is
    larger). The mean is removed. **Returns:** the converted signal (same length)."""
    if from_quantity == to_quantity:
        return np.asarray(signal, float)
    for q in (from_quantity, to_quantity):
        if q not in _ORDER:
            raise ValueError(
                f"convert_quantity: {q!r} is not displacement, velocity or acceleration"
            )
    x = np.asarray(signal, float)
    n = x.size
    _require_rate(sample_rate, "convert_quantity")
    f = np.fft.rfftfreq(n, 1.0 / sample_rate)
    df = f[1] - f[0]
    steps = _ORDER[from_quantity] - _ORDER[to_quantity]  # > 0: integrate
    if highpass_hz is None:
        highpass_hz = max(10 * df, 1.0) if steps > 0 else 0.0
    if highpass_hz < 0 or highpass_hz >= 0.5 * sample_rate:
        raise ValueError(f"highpass_hz = {highpass_hz} must be in [0, {0.5 * sample_rate})")
    spec = np.fft.rfft(x - x.mean())
    iw = 2j * np.pi * f
    keep = f >= max(highpass_hz, df * 0.5)
    out = np.zeros_like(spec)
    out[keep] = spec[keep] * iw[keep] ** (-steps)
    return np.fft.irfft(out, n)


def rotor_signal(result, channel: str, quantity: str = "displacement"):
    """A rotor channel of a [`bearingjax.SimulationResult`][] (`x, y, z, theta_x,
    theta_y`, or the rotor's axis at a station, `"x@0.05"`: `bearingjax._channels`) as
    displacement (m, rad), velocity (the solver's `q'`) or acceleration (`q'` differentiated in
    the frequency domain)."""
    names = ("x", "y", "z", "theta_x", "theta_y")
    if parse_station(channel) is not None:
        parts = {n: rotor_signal(result, n, quantity) for n in names}
        return station_signal(parts, channel)
    if channel not in names:
        raise ValueError(f"rotor_signal: channel {channel!r} is not one of {names}")
    if quantity not in _ORDER:
        raise ValueError(
            f"rotor_signal: quantity {quantity!r} is not displacement, velocity or acceleration"
        )
    i = names.index(channel)
    if quantity == "displacement":
        return np.asarray(result.q[:, i])
    v = np.asarray(result.qdot[:, i])
    if quantity == "velocity":
        return v
    return convert_quantity(v, 1.0 / float(result.dt), "velocity", "acceleration")


# ---- checks -------------------------------------------------------------------------------------


def _require_rate(rate, where):
    if rate is None:
        raise ValueError(
            f"{where}: no sample rate: the file does not give one; pass sample_rate=... (Hz)"
        )
    if not (
        isinstance(rate, (int, float, np.floating, np.integer)) and math.isfinite(rate) and rate > 0
    ):
        raise ValueError(f"{where}: sample rate {rate!r} must be a finite number > 0 (Hz)")


def check_signal(x, name: str, source: str, full_scale=None, clip_run: int = 4):
    """Refuse NaN/inf and clipped data: `clip_run` or more consecutive samples at the end of
    the range (`+-full_scale` when known, for integer formats the largest code; otherwise the
    signal's own extreme value, repeated exactly)."""
    x = np.asarray(x)
    bad = ~np.isfinite(x)
    if bad.any():
        i = int(np.argmax(bad))
        raise ValueError(
            f"{source}: channel {name!r} has {int(bad.sum())} NaN/inf samples (first at index {i})"
        )
    if x.size == 0:
        raise ValueError(f"{source}: channel {name!r} is empty")
    if clip_run and clip_run > 0:
        top = np.max(np.abs(x)) if full_scale is None else float(full_scale)
        for lvl in (top, -top):
            at = x >= lvl if lvl > 0 else x <= lvl
            if full_scale is None:
                at = x == lvl
            run = _longest_run(at)
            if top > 0 and run >= clip_run:
                raise ValueError(
                    f"{source}: channel {name!r} is clipped: {run} consecutive samples at "
                    f"{lvl:.6g} (the end of the range); lower the gain, or pass clip_run=0 to "
                    "accept it"
                )


def _longest_run(mask):
    if not mask.any():
        return 0
    m = np.concatenate([[0], mask.astype(np.int8), [0]])
    d = np.diff(m)
    starts, ends = np.flatnonzero(d == 1), np.flatnonzero(d == -1)
    return int((ends - starts).max())


# ---- raw readers: name -> (array, info), sample rate ---------------------------------------------


def _read_wav(path):
    import wave

    try:
        from scipy.io import wavfile
    except ImportError:  # pragma: no cover
        wavfile = None
    if wavfile is not None:
        rate, data = wavfile.read(path)
        dtype = data.dtype
    else:  # pragma: no cover
        with wave.open(str(path), "rb") as w:
            rate, width, nch = w.getframerate(), w.getsampwidth(), w.getnchannels()
            raw = w.readframes(w.getnframes())
        dtype = {1: np.uint8, 2: np.int16, 4: np.int32}[width]
        data = np.frombuffer(raw, dtype=dtype).reshape(-1, nch)
    data = data.reshape(len(data), -1)
    if np.issubdtype(dtype, np.integer):
        info = np.iinfo(dtype)
        if dtype == np.uint8:
            x = (data.astype(float) - 128.0) / 128.0
        else:
            x = data.astype(float) / (-float(info.min))
        fs_codes = 1.0  # normalised: full scale +-1 (the minimum code is exactly -1)
        clip_scale = float(info.max) / (-float(info.min)) if dtype != np.uint8 else 127 / 128
    else:
        x = data.astype(float)
        fs_codes, clip_scale = None, None
    out = {
        str(i): (x[:, i], {"full_scale": clip_scale if fs_codes else None})
        for i in range(x.shape[1])
    }
    return out, float(rate)


def _read_uff(path):
    pyuff = optional_import("pyuff", "reading UFF files")
    uff = pyuff.UFF(str(path))
    sets = uff.read_sets()
    sets = [sets] if isinstance(sets, dict) else list(sets)
    out, rates, spectra = {}, set(), {}
    for i, s in enumerate(sets):
        if s.get("type") != 58:
            continue
        name = str(s.get("id1", "")).strip() or f"{s.get('rsp_node')}:{s.get('rsp_dir')}"
        if name in out or name in spectra:
            name = f"{name}#{i}"
        q = _UFF_TYPES.get(int(s.get("ordinate_spec_data_type", 0) or 0))
        if int(s.get("abscissa_spacing", 1)) != 1:
            raise ValueError(f"{path}: dataset {i} ({name!r}) has uneven abscissa spacing")
        inc = float(s.get("abscissa_inc", 0.0) or 0.0)
        ft = int(s.get("func_type", 1))
        data = np.asarray(s["data"])
        if ft == 1:  # time response
            if inc <= 0:
                raise ValueError(
                    f"{path}: dataset {i} ({name!r}) has abscissa increment {inc}; no sample rate"
                )
            rates.add(round(1.0 / inc, 9))
            out[name] = (data.astype(float), {"quantity": q})
        else:  # spectra and response functions
            spectra[name] = (data, inc, q, ft, float(s.get("abscissa_min", 0.0) or 0.0))
    if spectra and out:
        raise ValueError(f"{path}: mixes time signals and spectra; read one kind")
    if spectra:
        return None, spectra
    if len(rates) > 1:
        raise ValueError(f"{path}: channels have different sample rates {sorted(rates)} Hz")
    return out, (rates.pop() if rates else None)


def _read_tdms(path):
    TdmsFile = optional_import("nptdms", "reading TDMS files").TdmsFile
    f = TdmsFile.read(str(path))
    out, rates = {}, set()
    for g in f.groups():
        for c in g.channels():
            inc = c.properties.get("wf_increment")
            if inc is not None:
                rates.add(round(1.0 / float(inc), 9))
            unit = c.properties.get("unit_string")
            out[f"{g.name}/{c.name}"] = (np.asarray(c[:], float), {"unit": unit})
    if len(rates) > 1:
        raise ValueError(f"{path}: channels have different sample rates {sorted(rates)} Hz")
    return out, (rates.pop() if rates else None)


def _read_csv(path):
    with open(path) as fh:
        header = [h.strip() for h in fh.readline().strip().split(",")]
    data = np.genfromtxt(path, delimiter=",", skip_header=1, ndmin=2)
    if data.shape[1] != len(header):
        raise ValueError(f"{path}: {data.shape[1]} columns but {len(header)} header names")
    cols = dict(zip(header, data.T))
    rate = None
    if header[0] in ("time_s", "t", "time"):
        rate = _rate_from_time(cols.pop(header[0]), path)
    return {k: (v, {}) for k, v in cols.items()}, rate


def _rate_from_time(t, path):
    t = np.asarray(t, float)
    if t.size < 2 or not np.all(np.isfinite(t)):
        raise ValueError(f"{path}: the time column needs >= 2 finite values")
    dt = np.diff(t)
    if dt.min() <= 0 or not np.allclose(dt, dt.mean(), rtol=1e-6, atol=0):
        raise ValueError(
            f"{path}: the time column is not uniformly increasing "
            f"(steps {dt.min():.6g}..{dt.max():.6g} s)"
        )
    return float(1.0 / dt.mean())


def _read_npz(path):
    z = np.load(path)
    rate = None
    if "sample_rate" in z.files:
        rate = float(z["sample_rate"])
    elif "time_s" in z.files:
        rate = _rate_from_time(z["time_s"], path)
    chans = {
        k: (np.asarray(z[k], float), {})
        for k in z.files
        if k not in ("sample_rate", "time_s") and z[k].ndim == 1
    }
    return chans, rate


_READERS = {
    "wav": _read_wav,
    "uff": _read_uff,
    "unv": _read_uff,
    "tdms": _read_tdms,
    "csv": _read_csv,
    "npz": _read_npz,
}


def _format_of(path, fmt):
    f = (fmt or Path(path).suffix.lstrip(".")).lower()
    f = {"58": "uff", "uf": "uff", "unv": "uff"}.get(f, f)
    if f not in _READERS:
        raise ValueError(
            f"{path}: unknown format {f!r}; one of {', '.join(sorted(_READERS))} (format=...)"
        )
    return f


def list_channels(path, format=None) -> list:
    """Names of the channels in a measured-data file (WAV: `"0", "1", ...`; UFF58: the
    `id1` of each dataset; TDMS: `"group/channel"`; CSV/NPZ: the column/array names)."""
    raw, _ = _READERS[_format_of(path, format)](path)
    return list(raw) if raw is not None else list(_)


def read_measured(
    path,
    channels=None,
    *,
    format=None,
    sample_rate=None,
    highpass_hz=None,
    clip_run: int = 4,
    full_scale=None,
):
    """Read measured time signals (or spectra) from a file and map them onto model channels.

    **Arguments:**

    - `path`: a `.uff`/`.unv` (dataset 58), `.wav`, `.tdms`, `.csv` (header
      `time_s,<ch>,...` or channels only, with `sample_rate`) or `.npz` (`sample_rate` or
      `time_s` and one array per channel) file; `format` overrides the suffix.
    - `channels`: mapping file channel -> model channel, given as a name (`"Fz[0]"`), a
      [`bearingjax.ChannelMap`][] or a dict of its fields; None keeps the file's names (which must
      then be model channel names). WAV channels are `"0", "1", ...`, normalised to +-1 full
      scale: give `calibration` (physical value of full scale) and `unit`.
    - `sample_rate` (Hz): required when the file has none; if the file has one, it must agree
      (to 1e-6, or 1e-5 for UFF58, whose header keeps 6 digits of the increment) and the exact
      value given here is used.
    - `highpass_hz`: lower limit of the integration (see [`bearingjax.convert_quantity`][]).
    - `clip_run`: refuse this many consecutive samples at the end of the range (0: off);
      `full_scale`: that end, when the file does not give it (in file units).

    **Returns:** [`bearingjax.MeasuredSignals`][] in the model's quantities (SI), or a
    [`bearingjax.MeasuredSpectrum`][] when the file holds spectra (UFF58 function types
    other than time response).

    **Raises:** `ValueError` naming the file and channel (missing channel with the closest
    name, missing or conflicting sample rate, NaN data, clipped data, a quantity that cannot be
    compared with the model channel).
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such file")
    fmt = _format_of(path, format)
    raw, rate = _READERS[fmt](path)
    if raw is None:
        return _uff_spectrum(path, rate, channels)
    src = str(path)
    # UFF58 headers store the abscissa increment with 6 significant digits (E13.5)
    rel = 1e-5 if fmt == "uff" else 1e-6
    if rate is not None and sample_rate is not None:
        if not math.isclose(rate, float(sample_rate), rel_tol=rel):
            raise ValueError(
                f"{src}: sample_rate = {sample_rate} Hz disagrees with the file's {rate:.9g} Hz"
            )
    rate = float(sample_rate) if sample_rate is not None else rate
    _require_rate(rate, src)
    maps = _maps(channels, raw, src)
    signals, units, notes = {}, {}, []
    for fname, cm in maps.items():
        x, info = raw[fname]
        fs = info.get("full_scale") if full_scale is None else full_scale
        check_signal(x, fname, src, fs, clip_run)
        q_model = model_quantity(cm.model)
        unit = cm.unit or (info.get("unit") if info.get("unit") in UNITS else None)
        q = cm.quantity or (UNITS[unit][0] if unit else None) or info.get("quantity") or q_model
        if unit is None:
            unit = _SI[q]
        if UNITS[unit][0] != q:
            raise ValueError(f"{src}: channel {fname!r}: unit {unit!r} is not a {q}")
        if q != q_model and not (q in _ORDER and q_model in _ORDER):
            raise ValueError(
                f"{src}: channel {fname!r} holds {q}; it cannot be compared with "
                f"model channel {cm.model!r} ({q_model})"
            )
        y = np.asarray(x, float) * cm.calibration * UNITS[unit][1]
        if q != q_model:
            y = convert_quantity(y, rate, q, q_model, highpass_hz)
            notes.append(
                f"{fname} -> {cm.model}: {q} converted to {q_model} in the frequency domain"
            )
        if cm.model in signals:
            raise ValueError(f"{src}: two file channels map onto model channel {cm.model!r}")
        signals[cm.model] = y
        units[cm.model] = _SI[q_model]
    return MeasuredSignals(signals, rate, units, src, notes)


def _maps(channels, raw, src):
    if channels is None:
        return {k: ChannelMap(k) for k in raw}
    out = {}
    for fname, spec in dict(channels).items():
        if fname not in raw:
            close = difflib.get_close_matches(str(fname), list(raw), n=1, cutoff=0.4)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise ValueError(f"{src}: no channel {fname!r}{hint} (has {', '.join(raw)})")
        if isinstance(spec, ChannelMap):
            out[fname] = spec
        elif isinstance(spec, str):
            out[fname] = ChannelMap(spec)
        elif isinstance(spec, dict):
            bad = set(spec) - {"model", "quantity", "unit", "calibration"}
            if bad:
                raise ValueError(
                    f"{src}: channel {fname!r}: unknown keys {sorted(bad)} "
                    "(model, quantity, unit, calibration)"
                )
            out[fname] = ChannelMap(**spec)
        else:
            raise ValueError(f"{src}: channel {fname!r}: give a model channel name or a table")
    return out


def _uff_spectrum(path, spectra, channels):
    from ._identify.measured import MeasuredSpectrum

    maps = _maps(channels, spectra, str(path))
    ch, f0, units = {}, None, {}
    cplx = any(np.iscomplexobj(spectra[k][0]) for k in maps)
    for fname, cm in maps.items():
        data, inc, q, ft, fmin = spectra[fname]
        if inc <= 0:
            raise ValueError(f"{path}: spectrum {fname!r} has frequency increment {inc}")
        if abs(fmin) > 1e-9 * inc:
            raise ValueError(f"{path}: spectrum {fname!r} starts at {fmin} Hz, need 0 Hz")
        f = np.arange(len(data)) * inc
        if f0 is not None and (len(f) != len(f0) or not np.allclose(f, f0)):
            raise ValueError(f"{path}: spectra on different frequency grids")
        f0 = f
        q_model = model_quantity(cm.model)
        qq = cm.quantity or q or q_model
        y = np.asarray(data) * cm.calibration * (UNITS[cm.unit][1] if cm.unit else 1.0)
        if qq != q_model:
            steps = _ORDER[qq] - _ORDER[q_model]
            iw = 2j * np.pi * f
            y = np.where(f > 0, y * np.where(f > 0, iw, 1.0) ** (-steps), 0.0)
            if not cplx:
                y = np.abs(y)
        ch[cm.model] = y
        units[cm.model] = _SI[q_model]
    return MeasuredSpectrum(f0, ch, cplx, units)


def read_measured_table(table: dict, is_complex: bool = False):
    """The `[measured]` table of a configuration file (keys `file`, `format`,
    `sample_rate_hz`, `highpass_hz`, `channels`, `clip_run`, `full_scale`, and for a Welch
    spectrum of a long record `segment_s` and `overlap`) -> [`bearingjax.MeasuredSpectrum`][]."""
    t = dict(table)
    r = read_measured(
        t["file"],
        t.get("channels"),
        format=t.get("format"),
        sample_rate=t.get("sample_rate_hz"),
        highpass_hz=t.get("highpass_hz"),
        clip_run=t.get("clip_run", 4),
        full_scale=t.get("full_scale"),
    )
    if not isinstance(r, MeasuredSignals):
        return r
    return r.spectrum(is_complex, t.get("segment_s"), t.get("overlap", 0.5))

"""Measured-data readers: files written by pyuff (UFF58), the stdlib `wave` module and npTDMS
read back with the right numbers, channel mapping, units, integration of acceleration, and
clear errors for missing sample rates, channels, clipped and NaN data."""

import wave

import numpy as np
import pytest

import bearingjax as bj
from bearingjax._readers import (
    ChannelMap,
    convert_quantity,
    list_channels,
    read_measured,
)

FS = 8192.0
N = 4096
T = np.arange(N) / FS
F1 = 500.0  # exactly on a bin (df = 2 Hz)


def _sine(amp=1.0, f=F1):
    return amp * np.sin(2 * np.pi * f * T)


def test_uff58_round_trip_with_integration(tmp_path):
    pyuff = pytest.importorskip("pyuff")
    acc = _sine(3.0)  # m/s^2
    force = 2.0 + _sine(50.0, 1000.0)
    path = tmp_path / "meas.uff"
    uff = pyuff.UFF(str(path))
    for name, data, code in (("accel x", acc, 12), ("force z", force, 13)):
        uff.write_sets(
            pyuff.prepare_58(
                func_type=1,
                rsp_node=1,
                rsp_dir=1,
                ref_dir=1,
                ref_node=1,
                data=data,
                x=T,
                id1=name,
                rsp_ent_name="rotor",
                ref_ent_name="rotor",
                abscissa_spacing=1,
                abscissa_spec_data_type=17,
                ordinate_spec_data_type=code,
                orddenom_spec_data_type=0,
            ),
            mode="add",
        )
    assert list_channels(path) == ["accel x", "force z"]
    # the header keeps 6 digits of the increment: the file alone gives FS to 1e-5
    assert read_measured(path, {"force z": "Fz[0]"}).sample_rate == pytest.approx(FS, rel=1e-5)
    m = read_measured(path, {"accel x": "x", "force z": "Fz[0]"}, sample_rate=FS)
    assert m.sample_rate == FS
    # the file says acceleration (code 12): integrated twice into displacement, -a/w^2
    w = 2 * np.pi * F1
    np.testing.assert_allclose(m.signals["x"], -acc / w**2, atol=1e-6 * 3.0 / w**2)
    np.testing.assert_allclose(m.signals["Fz[0]"], force, rtol=1e-10)  # ASCII: 12 digits
    assert m.units == {"x": "m", "Fz[0]": "N"}
    spec = m.spectrum()
    k = int(F1 * N / FS)
    assert spec.channels["x"][k] == pytest.approx(3.0 / w**2, rel=1e-3)  # Hann on a bin
    with pytest.raises(ValueError, match="no channel 'accel y'; did you mean 'accel x'"):
        read_measured(path, {"accel y": "x"})
    with pytest.raises(ValueError, match="cannot be compared with model channel 'Fz"):
        read_measured(path, {"accel x": "Fz[0]"})


def _write_wav(path, data_int16, rate=int(FS)):
    with wave.open(str(path), "wb") as w:
        w.setnchannels(data_int16.shape[1])
        w.setsampwidth(2)
        w.setframerate(rate)
        w.writeframes(np.ascontiguousarray(data_int16).tobytes())


def test_wav_calibration_units_and_clipping(tmp_path):
    a = np.round(0.5 * 32767 * np.sin(2 * np.pi * F1 * T)).astype(np.int16)
    b = np.round(0.25 * 32767 * np.cos(2 * np.pi * F1 * T)).astype(np.int16)
    path = tmp_path / "rec.wav"
    _write_wav(path, np.stack([a, b], axis=1))
    # channel 0: a velocity probe, full scale = 20 mm/s; channel 1: a force sensor, 4 kN FS
    m = read_measured(
        path,
        {
            "0": ChannelMap("y", quantity="velocity", unit="mm/s", calibration=20.0),
            "1": {"model": "Fx[1]", "unit": "kN", "calibration": 4.0},
        },
    )
    assert m.sample_rate == FS
    np.testing.assert_allclose(m.signals["Fx[1]"], b / 32768 * 4e3, rtol=1e-12)
    w = 2 * np.pi * F1
    vel = a / 32768 * 20e-3
    # displacement of a velocity sin(wt) is -cos(wt)/w
    np.testing.assert_allclose(
        m.signals["y"],
        -0.5 * 32767 / 32768 * 20e-3 * np.cos(w * T) / w,
        atol=1e-4 * np.max(np.abs(vel)) / w,
    )
    clipped = a.copy()
    clipped[100:110] = 32767
    _write_wav(tmp_path / "clip.wav", np.stack([clipped, b], axis=1))
    with pytest.raises(ValueError, match=r"channel '0' is clipped: 10 consecutive samples"):
        read_measured(tmp_path / "clip.wav", {"0": "Fz[0]"})
    with pytest.raises(ValueError, match="disagrees with the file's 8192 Hz"):
        read_measured(path, {"1": "Fz[0]"}, sample_rate=10000.0)


def test_tdms_round_trip(tmp_path):
    nptdms = pytest.importorskip("nptdms")
    path = tmp_path / "m.tdms"
    fz = 1e4 + _sine(10.0)
    with nptdms.TdmsWriter(str(path)) as w:
        w.write_segment(
            [
                nptdms.ChannelObject(
                    "bearing0", "Fz", fz, properties={"wf_increment": 1.0 / FS, "unit_string": "N"}
                )
            ]
        )
    m = read_measured(path, {"bearing0/Fz": "Fz[0]"})
    assert m.sample_rate == pytest.approx(FS, rel=1e-12)
    np.testing.assert_allclose(m.signals["Fz[0]"], fz)
    # feeds MeasuredSpectrum exactly as the model's own signals do
    ref = bj.MeasuredSpectrum.from_signals({"Fz[0]": fz}, sample_rate=FS, is_complex=False)
    np.testing.assert_allclose(m.spectrum().channels["Fz[0]"], ref.channels["Fz[0]"])


def test_csv_time_signals_and_errors(tmp_path):
    x = _sine(1e-6)
    p = tmp_path / "t.csv"
    np.savetxt(p, np.column_stack([T, x]), delimiter=",", header="time_s,x", comments="")
    m = read_measured(p)
    assert m.sample_rate == pytest.approx(FS, rel=1e-6)
    np.testing.assert_allclose(m.signals["x"], x)
    q = tmp_path / "nort.csv"
    bad = x.copy()
    bad[7] = np.nan
    np.savetxt(q, bad[:, None], delimiter=",", header="x", comments="")
    with pytest.raises(ValueError, match="no sample rate"):
        read_measured(q)
    with pytest.raises(ValueError, match=r"'x' has 1 NaN/inf samples \(first at index 7\)"):
        read_measured(q, sample_rate=FS)


def test_integration_is_the_inverse_of_differentiation():
    d = _sine(1e-6, 250.0) + _sine(3e-7, 1250.0)
    a = convert_quantity(d, FS, "displacement", "acceleration")
    w1, w2 = 2 * np.pi * 250.0, 2 * np.pi * 1250.0
    np.testing.assert_allclose(
        a, -(w1**2) * _sine(1e-6, 250.0) - w2**2 * _sine(3e-7, 1250.0), atol=1e-9 * w2**2
    )
    np.testing.assert_allclose(
        convert_quantity(a, FS, "acceleration", "displacement"), d, atol=1e-15
    )


def test_measured_table_of_a_config_file(tmp_path):
    from bearingjax._readers import read_measured_table
    from bearingjax._study import parse_config, tomllib

    a = np.round(0.5 * 32767 * np.sin(2 * np.pi * F1 * T)).astype(np.int16)
    _write_wav(tmp_path / "acc.wav", a[:, None])
    text = "\n".join(
        [
            "[bearings.b]",
            "n_balls = 16",
            "ball_diameter_mm = 22.23",
            "pitch_diameter_mm = 125.26",
            "inner_groove_radius_mm = 11.63",
            "outer_groove_radius_mm = 11.63",
            "diametral_clearance_mm = 0.43",
            "[rotor]",
            "mass_kg = 0.86",
            "transverse_inertia_kg_m2 = 7.534e-3",
            "polar_inertia_kg_m2 = 3.985e-3",
            "[spindle]",
            "positions_mm = [-40.0, 40.0]",
            "speed_rpm = 10000.0",
            "preload_n = 10000.0",
            "[measured]",
            'file = "acc.wav"',
            "highpass_hz = 20.0",
            '[measured.channels."0"]',
            'model = "z"',
            'unit = "g"',
            "calibration = 10.0",
        ]
    )
    study = parse_config(tomllib.loads(text), "t.toml", base=tmp_path)
    spec = read_measured_table(study.measured)
    k = int(F1 * N / FS)
    w = 2 * np.pi * F1
    amp = 0.5 * 32767 / 32768 * 10.0 * 9.80665 / w**2  # 5 g peak at 500 Hz, as displacement
    assert spec.channels["z"][k] == pytest.approx(amp, rel=1e-3)
    assert spec.units == {"z": "m"} and not spec.is_complex
    # a long record's Welch spectrum: segments of 0.25 s (4 Hz bins), 3 at 50 % overlap
    long = text.replace("highpass_hz = 20.0", "highpass_hz = 20.0\nsegment_s = 0.25\noverlap = 0.5")
    welch = parse_config(tomllib.loads(long), "t.toml", base=tmp_path)
    ws = read_measured_table(welch.measured)
    assert ws.welch == (3, 1024) and ws.resolution == 4.0
    assert ws.channels["z"][125] == pytest.approx(amp, rel=1e-3)


def test_npz_signals(tmp_path):
    fz = 1e4 + _sine(5.0)
    np.savez(tmp_path / "s.npz", sample_rate=FS, force=fz)
    m = read_measured(
        tmp_path / "s.npz", {"force": {"model": "Fz[1]", "unit": "kN", "calibration": 1e-3}}
    )
    np.testing.assert_allclose(m.signals["Fz[1]"], fz, rtol=1e-15)
    with pytest.raises(ValueError, match="unit 'kN' is a force, not a acceleration|unit 'kN'"):
        read_measured(
            tmp_path / "s.npz",
            {"force": {"model": "Fz[1]", "unit": "kN", "quantity": "acceleration"}},
        )


def test_rotor_stations_are_the_bearings_rigid_motion():
    """A sensor at axial station `a` sees the rotor's axis there: `x + a theta_y`,
    `y - a theta_x`, `z`, exactly the rigid-body motion the bearings see at their stations
    (Eq 10's `_rigid_motion` at azimuth 0 and 90 degrees, radius 0); the names are parsed
    strictly, a reader's channel map and `rotor_signal` take them, with every quantity."""
    import jax.numpy as jnp

    from bearingjax._bearing import _rigid_motion
    from bearingjax._channels import parse_station, station_signal
    from bearingjax._readers import ChannelMap, model_quantity

    rng = np.random.default_rng(0)
    q = rng.normal(size=5) * np.array([1e-6, 1e-6, 1e-6, 1e-5, 1e-5])
    ch = dict(zip(("x", "y", "z", "theta_x", "theta_y"), q))
    for a in (-0.06, 0.0, 0.125):
        cos = jnp.array([1.0, 0.0])
        sin = jnp.array([0.0, 1.0])
        u_r, u_z = _rigid_motion(jnp.asarray(q), 0.0, a, cos, sin)
        name = f"{a:+g}"
        assert station_signal(ch, f"x@{name}") == pytest.approx(float(u_r[0]), rel=1e-14)
        assert station_signal(ch, f"y@{name}") == pytest.approx(float(u_r[1]), rel=1e-14)
        assert station_signal(ch, f"z@{name}") == pytest.approx(float(u_z[0]), rel=1e-14)
    assert parse_station("x@-6e-2") == ("x", -0.06) and parse_station("y@.5") == ("y", 0.5)
    for bad in ("x@", "q@1", "x@abc", "x", "theta_x@0.1", "x@0.1m"):
        assert parse_station(bad) is None, bad
    assert model_quantity("x@0.05") == "displacement"
    ChannelMap(model="y@-0.06", quantity="acceleration")  # integrated into displacement
    with pytest.raises(ValueError, match=r"or a rotor station x@<m>"):
        model_quantity("x@here")

    t = np.arange(1024) / FS
    scales = np.arange(1.0, 6.0)
    result = type("Result", (), {})()  # what rotor_signal reads of a SimulationResult
    result.dt = 1.0 / FS
    result.q = np.sin(2 * np.pi * 50 * t)[:, None] * scales
    result.qdot = 2 * np.pi * 50 * np.cos(2 * np.pi * 50 * t)[:, None] * scales

    for quantity in ("displacement", "velocity", "acceleration"):
        parts = {n: bj.rotor_signal(result, n, quantity) for n in ("x", "theta_y")}
        np.testing.assert_allclose(bj.rotor_signal(result, "x@0.1", quantity),
                                   parts["x"] + 0.1 * parts["theta_y"], rtol=1e-13)  # fmt: skip

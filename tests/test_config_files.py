"""Configuration files: the paper's cases as TOML, round trip objects -> TOML -> objects, and
the messages for bad files (file, table, key, closest valid name)."""

import math
from pathlib import Path

import jax
import numpy as np
import pytest

import bearingjax as bj
from bearingjax._study import ConfigError, load_config, parse_config, tomllib
from bearingjax._study_toml import save_config, to_toml

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def _leaves_equal(a, b, rtol=0.0):
    la, ta = jax.tree_util.tree_flatten(a)
    lb, tb = jax.tree_util.tree_flatten(b)
    assert ta == tb
    for x, y in zip(la, lb):
        np.testing.assert_allclose(np.asarray(x), np.asarray(y), rtol=rtol, atol=1e-300)


@pytest.mark.parametrize("case", [1, 2])
def test_example_files_are_the_paper_cases(case):
    study = load_config(EXAMPLES / f"jang_jeong_2004_case{case}.toml")
    _leaves_equal(study.spindle, bj.presets.jang_jeong_2004())
    _leaves_equal(study.waviness, bj.presets.jang_jeong_2004_case(case))
    assert study.simulation["duration"] == 0.2 and study.simulation["sample_rate"] == 20000.0
    assert study.output == (EXAMPLES / f"out/case{case}").resolve()


def test_iso_rig_example_is_the_preset():
    """examples/iso15242_rig.toml is `presets.iso15242_rig()` (one bearing, the test load its
    thrust), with a spectral Monte Carlo judged on the three ISO 15242 bands at once."""
    study = load_config(EXAMPLES / "iso15242_rig.toml")
    _leaves_equal(study.spindle, bj.presets.iso15242_rig())
    assert float(study.spindle.thrust) == bj.presets.ISO15242_AXIAL_LOADS["6304"]
    mc = study.monte_carlo
    assert mc["method"] == "spectral"
    assert sorted(mc["limits"]) == [f"b0.velocity_radial.{b}" for b in ("high", "low", "medium")]
    (dist,) = mc["distribution"]
    assert dist.n_balls == 7


def test_round_trip_objects_toml_objects(tmp_path):
    sp = bj.presets.jang_jeong_2004(speed_rpm=7300.0, arrangement="back_to_back", preload=8e3)
    b2 = bj.BallBearing.from_mm(
        12, 10.0, 60.0, 5.2, 5.3, 0.05, material=bj.Material(200e9, 0.29, 7800.0)
    )
    sp = bj.Spindle(
        rotor=sp.rotor,
        bearings=(sp.bearings[0], b2),
        positions=(-0.03, 0.05),
        contact_signs=(1.0, -1.0),
        speed=sp.speed,
        preload=sp.preload,
        preload_mode="position",
        gyroscopic=False,
        loads=(
            bj.PointLoad((10.0, -200.0, 5.0), station=0.01, moment=(1.0, -2.0)),
            bj.Unbalance(1e-5, station=-0.02, phase=0.5),
        ),
    )
    rng = np.random.default_rng(3)
    w = (
        bj.Waviness(
            16,
            inner_radial=bj.RaceWaviness((15, 16), [1e-6, 0.3e-6], [0.1, 2.0]),
            outer_axial=bj.RaceWaviness.single(3, 2e-7, -1.0),
            balls=bj.BallWaviness(
                (2, 4), rng.uniform(0, 1e-6, (16, 2)), rng.uniform(0, 6, (16, 2))
            ),
            oversize=rng.uniform(-1e-6, 1e-6, 16),
        ),
        bj.Waviness(12, outer_radial=bj.RaceWaviness.single(12, 1e-6)),
    )
    sim = {
        "duration": 0.1,
        "transient": 0.02,
        "sample_rate": 10000.0,
        "solver": "tsit5",
        "rtol": 1e-8,
        "atol": 1e-10,
        "numerical_damping": 0.0,
        "channels": ["x", "Fz[1]"],
    }
    path = save_config(tmp_path / "study.toml", sp, w, sim, output="res", title="round trip")
    back = load_config(path)
    _leaves_equal(back.spindle, sp)  # mm -> m and rpm -> rad/s: exact here
    _leaves_equal(back.waviness, w, rtol=1e-14)  # degrees -> radians: last-bit rounding
    assert back.spindle.preload_mode == "position" and not back.spindle.gyroscopic
    assert back.simulation == sim and back.title == "round trip"
    assert back.output == (tmp_path / "res").resolve()
    # the text is valid TOML that tomllib reads on its own
    assert tomllib.loads(to_toml(sp, w))["spindle"]["contact_signs"] == [1, -1]


BASE = (EXAMPLES / "jang_jeong_2004_case1.toml").read_text()


def _parse(text):
    return parse_config(tomllib.loads(text), "t.toml")


def test_unknown_key_names_the_closest_valid_one():
    with pytest.raises(
        ConfigError,
        match=r"t.toml: \[bearings.table2\]: unknown key "
        r"'ball_diameter'; did you mean 'ball_diameter_mm'",
    ):
        _parse(BASE.replace("ball_diameter_mm", "ball_diameter"))
    with pytest.raises(ConfigError, match=r"\[spindle\].*'sped_rpm'; did you mean 'speed_rpm'"):
        _parse(BASE.replace("speed_rpm = 10000.0", "sped_rpm = 10000.0"))
    with pytest.raises(
        ConfigError,
        match=r"component: 'inner_radail' is not one of .*did you "
        r"mean 'inner_radial'",
    ):
        _parse(BASE.replace('"inner_radial"', '"inner_radail"'))


def test_spindle_loads_from_the_file():
    """[[spindle.load]] tables: a point load, an unbalance in g mm, gravity; bad ones named."""
    loads = (
        '\n[[spindle.load]]\nkind = "point"\nforce_n = [0.0, -500.0, 0.0]\nstation_mm = 10.0\n'
        '\n[[spindle.load]]\nkind = "unbalance"\nmass_eccentricity_g_mm = 20.0\n'
        "phase_deg = 90.0\n"
        '\n[[spindle.load]]\nkind = "gravity"\n'
    )
    text = BASE.replace("\n[[waviness]]", loads + "\n[[waviness]]", 1)
    sp = _parse(text).spindle
    point, unb, grav = sp.loads
    assert np.allclose(np.asarray(point.force), [0.0, -500.0, 0.0]) and float(point.station) == 0.01
    assert float(unb.mass_eccentricity) == pytest.approx(2e-5)
    assert float(unb.phase) == pytest.approx(np.pi / 2)
    assert float(grav.force[1]) == pytest.approx(-float(sp.rotor.mass) * 9.80665)
    with pytest.raises(ConfigError, match=r"\[spindle.load #1\].*'force'; did you mean 'force_n'"):
        _parse(text.replace("force_n =", "force =", 1))
    with pytest.raises(ConfigError, match=r"\[spindle.load #2\] mass_eccentricity_g_mm: Unbalance"):
        _parse(text.replace("mass_eccentricity_g_mm = 20.0", "mass_eccentricity_g_mm = -1.0"))
    with pytest.raises(ConfigError, match=r"\[spindle.load #1\] kind: 'pont' is not one"):
        _parse(text.replace('kind = "point"', 'kind = "pont"'))


def test_spindle_housings_from_the_file(tmp_path):
    """[[spindle.housing]] tables, by springs and dampers or by frequencies; written back by
    save_config; mistakes named with the table and key."""
    housing = (
        "\n[[spindle.housing]]\nbearing = 1\nmass_kg = 2.5\nradial_stiffness_n_per_m = 3e8\n"
        "axial_stiffness_n_per_m = 5e8\nradial_damping_n_s_per_m = 100.0\n"
        "\n[[spindle.housing]]\nbearing = 0\nmass_kg = 2.0\nradial_hz = 3000.0\n"
        "axial_hz = 4000.0\n"
    )
    text = BASE.replace("\n[[waviness]]", housing + "\n[[waviness]]", 1)
    study = _parse(text)
    h0, h1 = study.spindle.housings
    want = bj.Housing.from_frequencies(2.0, 3000.0, 4000.0, 0.02)
    _leaves_equal(h0, want)
    assert float(h1.mass) == 2.5 and float(h1.axial_stiffness) == 5e8
    assert float(h1.radial_damping) == 100.0 and float(h1.axial_damping) == 0.0
    path = save_config(tmp_path / "h.toml", study.spindle, study.waviness)
    _leaves_equal(load_config(path).spindle.housings, study.spindle.housings)
    with pytest.raises(ConfigError, match=r"\[spindle.housing #1\] mass_kg: Housing.mass"):
        _parse(text.replace("mass_kg = 2.5", "mass_kg = -2.5"))
    with pytest.raises(ConfigError, match=r"\[spindle.housing #2\].*not both"):
        _parse(
            text.replace("axial_hz = 4000.0", "axial_hz = 4000.0\naxial_stiffness_n_per_m = 1e8")
        )
    with pytest.raises(ConfigError, match=r"\[spindle.housing #2\] bearing: 1 .*has a housing"):
        _parse(text.replace("bearing = 0\nmass_kg = 2.0", "bearing = 1\nmass_kg = 2.0"))
    with pytest.raises(ConfigError, match=r"did you mean 'radial_hz'"):
        _parse(text.replace("radial_hz =", "radial_hertz ="))


def test_bad_value_gets_the_constructor_message_with_table_and_key():
    with pytest.raises(
        ConfigError,
        match=r"\[bearings.table2\] diametral_clearance_mm: "
        r"diametral_clearance \(m\) = 0.01 is outside the valid range",
    ):
        _parse(BASE.replace("diametral_clearance_mm = 0.43", "diametral_clearance_mm = 10.0"))
    with pytest.raises(ConfigError, match=r"\[rotor\] mass_kg: mass \(kg\) = -1"):
        _parse(BASE.replace("mass_kg = 0.86", "mass_kg = -1.0"))
    with pytest.raises(ConfigError, match=r"\[spindle\] speed_rpm: expected a number"):
        _parse(BASE.replace("speed_rpm = 10000.0", 'speed_rpm = "fast"'))
    with pytest.raises(ConfigError, match=r"\[waviness #1\] amplitude_um: 2 values for 1 orders"):
        _parse(
            BASE.replace(
                'amplitude_um = [1.0]\nphase_deg = "random"',
                'amplitude_um = [1.0, 2.0]\nphase_deg = "random"',
            )
        )


def test_monte_carlo_table():
    """[monte_carlo] builds one WavinessDistribution per bearing in SI; mistakes are refused
    with the file, the table and the key."""
    mc = BASE + (
        '\n[monte_carlo]\nsamples = 10\nlimits = { "b0.velocity_radial.high" = 1e-4 }\n'
        '[[monte_carlo.laws]]\nbearing = 1\ncomponent = "inner_radial"\norder_range = [2, 5]\n'
        'law = "uniform"\nscale_um = 0.2\n'
        '[[monte_carlo.laws]]\nbearing = "all"\ncomponent = "balls"\norders = [2]\n'
        "power_law_exponent = 1.0\ntotal_rms_um = 0.1\n"
        "[[monte_carlo.oversize]]\nbearing = 0\nstd_um = 0.3\n"
    )
    s = _parse(mc)
    d0, d1 = s.monte_carlo["distribution"]
    assert s.monte_carlo["samples"] == 10 and s.monte_carlo["limits"] == {
        "b0.velocity_radial.high": 1e-4
    }
    assert d1.inner_radial.orders == (2, 3, 4, 5) and d0.inner_radial is None
    assert float(d1.inner_radial.scale[0]) == pytest.approx(0.2e-6, rel=1e-12)
    assert float(d0.oversize_std) == pytest.approx(0.3e-6) and float(d1.oversize_std) == 0.0
    # power law of one order: its RMS sqrt(E[A^2]/2) is the total RMS
    assert float(np.sqrt(d0.balls.mean_square()[0] / 2)) == pytest.approx(0.1e-6, rel=1e-9)
    with pytest.raises(ConfigError, match=r"\[monte_carlo.laws #1\].*'compnent'.*'component'"):
        _parse(
            mc.replace(
                'component = "inner_radial"\norder_range', 'compnent = "inner_radial"\norder_range'
            )
        )
    with pytest.raises(ConfigError, match=r"\[monte_carlo.laws #1\] law: 'gauss' is not one"):
        _parse(mc.replace('law = "uniform"', 'law = "gauss"'))
    with pytest.raises(ConfigError, match="nothing is random"):
        _parse(BASE + "\n[monte_carlo]\nsamples = 10\n")
    # The forward model: the time solve by default, the spectral engine or the first-order path.
    assert s.monte_carlo["method"] == "time"
    spec = _parse(mc.replace("samples = 10", 'samples = 10\nmethod = "spectral"'))
    assert spec.monte_carlo["method"] == "spectral"
    with pytest.raises(ConfigError, match=r"\[monte_carlo\].*method: 'fft' must be 'time'"):
        _parse(mc.replace("samples = 10", 'samples = 10\nmethod = "fft"'))
    # The steady state's band levels by default; each record's own on request.
    assert s.monte_carlo["levels"] == "steady"
    rec = _parse(mc.replace("samples = 10", 'samples = 10\nlevels = "record"'))
    assert rec.monte_carlo["levels"] == "record"
    with pytest.raises(ConfigError, match=r"\[monte_carlo\].*levels: 'bins' must be 'steady'"):
        _parse(mc.replace("samples = 10", 'samples = 10\nlevels = "bins"'))


def test_units_are_converted_at_the_edge():
    s = _parse(BASE.replace("phase_deg = [0.0]", "phase_deg = [90.0]"))
    assert math.isclose(float(s.waviness[1].inner_radial.phases[0]), math.pi / 2, rel_tol=1e-15)
    assert float(s.spindle.bearings[0].ball_diameter) == 22.23e-3
    assert math.isclose(float(s.spindle.speed), 10000 * 2 * math.pi / 60, rel_tol=1e-15)
    ident = _parse(
        BASE + '\n[identification]\nmeasured = "m.csv"\ntransient_s = 0.01\n'
        '[[identification.unknowns]]\nbearing = 0\ncomponent = "balls"\norder = 2\n'
        "initial_um = 1.5\n[[identification.unknowns]]\nbearing = 1\n"
        'component = "inner_radial"\norder = 16\nkind = "phase"\n'
        "initial_deg = 45.0\n"
    ).identification
    (u0, v0), (u1, v1) = ident["unknowns"]
    assert u0 == bj.Unknown(0, "balls", 2) and v0 == 1.5e-6
    assert u1.kind == "phase" and math.isclose(v1, math.pi / 4)
    assert ident["transient"] == 0.01


def test_identification_misfit_and_exclusions():
    head = BASE + '\n[identification]\nmeasured = "m.csv"\nmisfit = "likelihood"\n'
    unk = '[[identification.unknowns]]\nbearing = 0\ncomponent = "balls"\norder = 2\n'
    ident = _parse(
        head + "[identification.exclude]\nshaft_orders = [1, 2]\nmains_hz = 60.0\n"
        "mains_harmonics = 3\nfrequencies_hz = [1234.5]\n" + unk
    ).identification
    assert ident["misfit"] == "likelihood"
    assert ident["exclude"] == bj.Exclusions(
        shaft_orders=(1, 2), mains=60.0, mains_harmonics=3, frequencies=(1234.5,)
    )
    with pytest.raises(ConfigError, match=r"identification.exclude.*mains must be a frequency"):
        _parse(head + "[identification.exclude]\nmains_hz = -50.0\n" + unk)
    with pytest.raises(ConfigError, match="mains_herz"):
        _parse(head + "[identification.exclude]\nmains_herz = 50.0\n" + unk)


def test_identification_nuisance_table():
    head = BASE + '\n[identification]\nmeasured = "m.csv"\nmethod = "spectral"\n'
    unk = '[[identification.unknowns]]\nbearing = 0\ncomponent = "balls"\norder = 2\n'
    ident = _parse(head + "[identification.nuisance]\nspeed = 0.01\ngains = 0.1\n" + unk)
    assert ident.identification["nuisance"] == bj.Nuisance(speed=0.01, gains=0.1)
    per = _parse(head + '[identification.nuisance]\nsearch = 2\ngains = {"Fz[0]" = 0.05}\n' + unk)
    assert per.identification["nuisance"] == bj.Nuisance(gains={"Fz[0]": 0.05}, search=2)
    with pytest.raises(ConfigError, match=r"identification.nuisance.*speed = 2.0.*\(0, 0.2\]"):
        _parse(head + "[identification.nuisance]\nspeed = 2.0\n" + unk)
    with pytest.raises(ConfigError, match="sped"):
        _parse(head + "[identification.nuisance]\nsped = 0.01\n" + unk)


def test_identification_posterior_model_error_and_damping_keys():
    head = BASE + '\n[identification]\nmeasured = "m.csv"\nmethod = "spectral"\n'
    unk = '[[identification.unknowns]]\nbearing = 0\ncomponent = "balls"\norder = 2\n'
    s = _parse(head + "model_error = 0.01\ndamping_ratio = 0.02\n[identification.posterior]\n"
               "draws = 200\nchains = 2\nadjust = false\n" + unk)  # fmt: skip
    ident = s.identification
    assert ident["posterior"] == {"draws": 200, "chains": 2, "adjust": False}
    assert ident["model_error"] == 0.01 and ident["damping_ratio"] == 0.02
    with pytest.raises(ConfigError, match=r"identification.posterior.*draws must be an integer"):
        _parse(head + "[identification.posterior]\ndraws = 5\n" + unk)
    with pytest.raises(ConfigError, match="chans"):
        _parse(head + "[identification.posterior]\nchans = 2\n" + unk)

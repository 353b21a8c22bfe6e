"""Bearing coefficients over speed and their export to ROSS: a ROSS rotor (stiff massless shaft,
the paper's mass and inertias as one disk) on the exported bearings has the natural frequencies
bearingjax computes with the bearings' tilt rows zeroed (what ROSS cannot carry).

Tolerance: the only modelling difference left is the shaft's flexibility (E = 2e15 Pa, 200 mm
diameter: bending stiffness ~1e7 times the bearings'), so 1e-6 relative."""

import os
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

import bearingjax as bj
from bearingjax._coefficients import bearing_coefficients, to_centre

ROOT = Path(__file__).resolve().parent.parent
# The ROSS extra, tested for real by the long tests (.ci/run): its statics compile for ~30 s.
pytestmark = pytest.mark.slow
SPEEDS = [8000.0, 10000.0, 12000.0, 14000.0]


@pytest.fixture(scope="module")
def coefficients(paper_spindle):
    return bearing_coefficients(paper_spindle, SPEEDS, numerical_damping=0.0)


def test_local_coefficients_are_the_spindle_stiffness(paper_spindle, coefficients):
    k = np.asarray(bj.bearing_stiffness(paper_spindle))  # 10000 rpm, about the mass centre
    for c in coefficients:
        np.testing.assert_allclose(
            to_centre(c.stiffness[1], c.position),
            k[c.index],
            rtol=1e-12,
            atol=1e-6 * np.abs(k).max(),
        )
        assert c.kxx[1] == pytest.approx(k[c.index, 0, 0], rel=1e-12)
    # about its own centre, the translation-tilt coupling is the bearing's own (its contact
    # lines are inclined): mirror-symmetric for the face-to-face pair
    a, b = coefficients
    np.testing.assert_allclose(a.stiffness[:, 0, 4], -b.stiffness[:, 0, 4], rtol=1e-9)
    np.testing.assert_allclose(a.stiffness[:, 3, 3], b.stiffness[:, 3, 3], rtol=1e-9)
    # axisymmetric under pure preload: kxx = kyy, no cross terms; centrifugal softening
    c0 = coefficients[0]
    np.testing.assert_allclose(c0.kyy, c0.kxx, rtol=1e-12)
    assert np.all(np.abs(c0.kxy) < 1e-9 * c0.kxx)
    assert np.all(np.diff(c0.kxx) < 0)


def test_ross_rotor_matches_bearingjax_without_tilt(paper_spindle, coefficients):
    rs = pytest.importorskip("ross")
    from bearingjax._ross import OutsideSpeedTableWarning, natural_frequencies_without_tilt, to_ross

    with pytest.warns(UserWarning, match="no tilt stiffness"):
        brg0 = to_ross(coefficients[0], n=0)
    brg1 = to_ross(coefficients[1], n=2, warn_tilt=False, outside="raise")
    mat = rs.Material(name="stiff", rho=1e-6, E=2e15, Poisson=0.3)
    shaft = [
        rs.ShaftElement(
            L=0.04,
            idl=0.0,
            odl=0.2,
            material=mat,
            shear_effects=False,
            rotary_inertia=False,
            gyroscopic=False,
        )
        for _ in range(2)
    ]
    disk = rs.DiskElement(n=1, m=0.86, Id=7.534e-3, Ip=3.985e-3)  # at the mass centre
    rotor = rs.Rotor(shaft, [disk], [brg0, brg1])
    for rpm in (10000.0, 14000.0):
        modal = rotor.run_modal(rpm * 2 * np.pi / 60)
        ross_f = np.sort(modal.wd / (2 * np.pi))
        ours = natural_frequencies_without_tilt(paper_spindle, coefficients, rpm)
        for m in ours:
            near = ross_f[np.argmin(np.abs(ross_f - m.frequency))]
            assert near == pytest.approx(m.frequency, rel=1e-6), (rpm, m.name)
        assert len(ours) == 4 and ross_f[4] == pytest.approx(ours[3].frequency, rel=1e-6)
    # the radial and axial modes do not involve the tilt rows: equal to the full model's
    full = {m.name: m.frequency for m in bj.natural_frequencies(paper_spindle)}
    cut = {
        m.name: m.frequency
        for m in natural_frequencies_without_tilt(paper_spindle, coefficients, 10000.0)
    }
    assert cut["radial"] == pytest.approx(full["radial"], rel=1e-9)
    assert cut["axial"] == pytest.approx(full["axial"], rel=1e-9)
    assert cut["backward rocking"] > 1.2 * full["backward rocking"]  # documented consequence
    # outside the table: ROSS would extrapolate; the guard warns or refuses
    with pytest.raises(ValueError, match="outside its speed table"), warnings.catch_warnings():
        warnings.simplefilter("ignore", OutsideSpeedTableWarning)  # brg0 warns, brg1 raises
        rotor.run_modal(16000 * 2 * np.pi / 60)
    with pytest.warns(OutsideSpeedTableWarning):
        brg0.K(500.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error", OutsideSpeedTableWarning)
        brg0.K(1000.0)


def test_ross_import_chatter_is_kept_out_of_the_output():
    """ROSS's dependency CoolProp prints its REFPROP search (from C) and ccp warns about it on
    import; ``to_ross`` shows neither. Run in a fresh process, where ROSS is imported the
    first time."""
    pytest.importorskip("ross")
    code = (
        "import bearingjax as bj\n"
        "from bearingjax._coefficients import bearing_coefficients\n"
        "c = bearing_coefficients(bj.presets.jang_jeong_2004(), [10000.0], numerical_damping=0.0)\n"
        "el = bj.to_ross(c[0], n=0, warn_tilt=False)\n"
        "print('element', type(el).__mro__[1].__name__)\n"
    )
    r = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        cwd=ROOT,
        env=dict(os.environ, PYTHONPATH=str(ROOT)),
        timeout=600,
    )
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "element BearingElement", r.stdout
    for text in ("REFPROP", "CoolProp", "librefprop"):
        assert text not in r.stdout and text not in r.stderr, (r.stdout, r.stderr)

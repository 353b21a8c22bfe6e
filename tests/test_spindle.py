"""Spindle statics: stiffness by AD, natural frequencies, arrangement, Campbell data."""

import equinox as eqx
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import assert_rel

import bearingjax as bj

PAPER = bj.presets.JANG_JEONG_2004_MODES


@pytest.fixture(scope="module")
def modes(paper_spindle):
    return {m.name: m for m in bj.natural_frequencies(paper_spindle)}


def test_mode_names(modes):
    assert set(modes) == set(PAPER)
    assert modes["radial"].multiplicity == 2


@pytest.mark.parametrize("name", ["backward rocking", "forward rocking"])
def test_rocking_modes_within_10_percent(modes, name):
    assert_rel(modes[name].frequency, PAPER[name], 0.10, name)


def test_rocking_split_is_gyroscopic(modes, paper_spindle):
    # f_fwd - f_bwd = I_p Omega / (2 pi I_t) exactly for a decoupled tilt pair.
    r = paper_spindle.rotor
    split = modes["forward rocking"].frequency - modes["backward rocking"].frequency
    expected = float(r.polar_inertia * paper_spindle.speed / (2 * np.pi * r.transverse_inertia))
    assert_rel(split, expected, 1e-6, "rocking split")
    assert_rel(split, 745.0 - 657.0, 0.01, "paper's 88 Hz split")


@pytest.mark.slow  # another spindle, its own compiles (21 s)
def test_back_to_back_contradicts_paper(paper_spindle):
    sp = bj.presets.jang_jeong_2004(arrangement="back_to_back")
    m = {x.name: x.frequency for x in bj.natural_frequencies(sp)}
    assert m["backward rocking"] > 1.5 * 657.0  # far from the paper: face-to-face it is


def test_stiffness_ad_matches_finite_differences(paper_spindle):
    offsets = paper_spindle.axial_offsets()
    k_ad = np.asarray(bj.rotor_stiffness(paper_spindle, offsets=offsets))
    h = np.array([1e-8, 1e-8, 1e-8, 1e-7, 1e-7])
    k_fd = np.zeros((5, 5))
    # one compiled load function for the ten evaluations (op-by-op dispatch took a minute)
    load = eqx.filter_jit(lambda sp, dq: bj.bearing_loads(sp, dq, offsets)[0].sum(0))
    for j in range(5):
        dq = jnp.zeros(5).at[j].set(h[j])
        k_fd[:, j] = -np.asarray(load(paper_spindle, dq) - load(paper_spindle, -dq)) / (2 * h[j])
    scale = np.abs(np.diag(k_ad))
    err = np.abs(k_ad - k_fd) / np.sqrt(np.outer(scale, scale))
    assert err.max() < 1e-5, err


def test_stiffness_symmetry_and_axisymmetry(paper_spindle):
    k = np.asarray(bj.rotor_stiffness(paper_spindle))
    assert_rel(k[0, 0], k[1, 1], 1e-9, "k_xx = k_yy")
    assert_rel(k[3, 3], k[4, 4], 1e-9, "k_tx = k_ty")
    assert np.all(k[np.diag_indices(5)] > 0)
    # Without F_c / M_G the contact forces derive from a potential: K is symmetric.
    sp = bj.presets.jang_jeong_2004(centrifugal=False, gyroscopic=False)
    k0 = np.asarray(bj.rotor_stiffness(sp))
    d = np.sqrt(np.outer(np.diag(k0), np.diag(k0)))
    assert np.max(np.abs(k0 - k0.T) / d) < 1e-9
    # A symmetric pair decouples translation and tilt.
    assert abs(k[0, 4]) / np.sqrt(k[0, 0] * k[4, 4]) < 1e-9


def test_single_bearing_loads_balance_preload(paper_spindle):
    loads, balls = bj.bearing_loads(paper_spindle, jnp.zeros(5))
    # Each bearing pushes the centred rotor axially with the preload, in opposite directions.
    assert_rel(abs(loads[0, 2]), 10e3, 1e-9, "left axial")
    assert_rel(loads[0, 2], -loads[1, 2], 1e-12, "balance")
    assert np.max(np.abs(np.asarray(loads[:, [0, 1, 3, 4]]))) < 1e-6


def test_campbell_forward_rises_backward_falls(paper_spindle):
    c = bj.campbell(paper_spindle, [2000.0, 6000.0, 10000.0])
    split = c["forward rocking"] - c["backward rocking"]
    assert np.all(np.diff(split) > 0)
    # At low speed the pair merges toward the non-rotating rocking frequency.
    assert split[0] < split[-1] / 4


@pytest.mark.slow
def test_outer_race_rotation_runs_and_differs(paper_bearing):
    op_i = bj.operating_point(paper_bearing, 10e3, 10000)
    op_o = bj.operating_point(paper_bearing, 10e3, 10000, rotating="outer")
    # With the outer ring rotating the cage runs faster (f (1 + gamma)/2 at low speed).
    assert op_o.cage_frequency > op_i.cage_frequency
    low = bj.operating_point(paper_bearing, 10e3, 60.0, rotating="outer")
    g = float(
        paper_bearing.ball_diameter
        * jnp.cos(low.inner_contact_angle)
        / jnp.mean(low.balls.pitch_diameter)
    )
    assert_rel(low.cage_frequency, 0.5 * (1 + g), 1e-6, "outer-rotating cage limit")
    sp_o = bj.Spindle.two_bearing(
        bj.presets.jang_jeong_2004_rotor(),
        paper_bearing,
        0.08,
        10e3,
        10000.0,
        "face_to_face",
        rotating="outer",
    )
    names = {m.name for m in bj.natural_frequencies(sp_o)}
    assert "forward rocking" in names

"""Hertz contact: elliptic integrals, ellipticity, load-deflection constants."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.special as sp
from helpers import assert_rel, central_difference

import bearingjax.internal as bji
from bearingjax._hertz import race_curvatures


@pytest.mark.parametrize("m", [0.0, 0.1, 0.5, 0.9, 0.99, 0.9999])
def test_elliptic_integrals_match_scipy(m):
    k, e = bji.ellipk_ellipe(m)
    assert_rel(k, sp.ellipk(m), 1e-13, "K")
    assert_rel(e, sp.ellipe(m), 1e-13, "E")


def test_sphere_on_flat_is_classical_hertz():
    # kappa = 1: F = (4/3) E* sqrt(R) delta^1.5 with E* = E / (2 (1 - nu^2)).
    r, e, nu = 0.011, 208e9, 0.3
    rho = 1.0 / r
    # A nearly round contact (F(rho) -> 0 is a removable singularity of the kappa equation).
    k = bji.hertz_constant(rho, rho * (1 - 1e-9), 0.0, 0.0, e / (1 - nu**2))
    assert_rel(k, 4.0 / 3.0 * e / (2 * (1 - nu**2)) * np.sqrt(r), 1e-6, "K sphere-flat")


@pytest.mark.parametrize("race", ["inner", "outer"])
def test_hertz_constant_against_hamrock_brewe(paper_bearing, race):
    """Independent formula: Hamrock & Brewe (1983) curve fits, stated accuracy ~ 1-3 %."""
    b = paper_bearing
    r = b.inner_groove_radius if race == "inner" else b.outer_groove_radius
    rho = race_curvatures(b.ball_diameter, r, b.pitch_diameter, b.free_contact_angle, race)
    ep = b.material.contact_modulus
    k_exact = bji.hertz_constant(*rho, ep)
    rx = 1.0 / (rho[0] + rho[2])
    ry = 1.0 / (rho[1] + rho[3])
    kappa = 1.0339 * (ry / rx) ** 0.636
    ebar = 1.0003 + 0.5968 * rx / ry
    fbar = 1.5277 + 0.6023 * np.log(ry / rx)
    reff = 1.0 / (1.0 / rx + 1.0 / ry)
    q = 1000.0
    delta = fbar * ((9.0 / (2.0 * ebar * reff)) * (q / (np.pi * kappa * ep)) ** 2) ** (1.0 / 3.0)
    k_hb = q / delta**1.5
    assert_rel(k_exact, k_hb, 0.03, "K vs Hamrock-Brewe")
    # The ellipticity itself against the fit (within its ~3 %).
    f_rho = abs(rho[2] - rho[3]) / sum(rho)
    assert_rel(bji.ellipticity(f_rho), kappa, 0.03, "kappa")


def test_ellipticity_solves_its_equation_and_has_implicit_derivative():
    f = 0.92
    kappa = bji.ellipticity(f)
    m = 1 - 1 / kappa**2
    k, e = sp.ellipk(float(m)), sp.ellipe(float(m))
    f_back = ((kappa**2 + 1) * e - 2 * k) / ((kappa**2 - 1) * e)
    assert abs(float(f_back) - f) < 1e-13
    g = jax.grad(bji.ellipticity)(f)
    fd = central_difference(bji.ellipticity, f, 1e-6)
    assert_rel(g, fd, 1e-6, "dkappa/dF")


def test_paper_hertz_constants_magnitude(paper_bearing):
    # Harris' steel formula delta = 2.79e-4 delta* Q^(2/3) (sum rho)^(1/3) (mm, N) gives the
    # same K to ~1 % (2.79e-4 is E = 207 GPa rounded).
    b = paper_bearing
    for race, k in (("inner", b.inner_hertz_constant), ("outer", b.outer_hertz_constant)):
        r = b.inner_groove_radius if race == "inner" else b.outer_groove_radius
        rho = np.array(
            race_curvatures(b.ball_diameter, r, b.pitch_diameter, b.free_contact_angle, race)
        )
        rho_mm = rho * 1e-3
        kappa = bji.ellipticity(abs(rho[2] - rho[3]) / rho.sum())
        kk, ee = bji.ellipk_ellipe(1 - 1 / kappa**2)
        dstar = 2 * kk / np.pi * (np.pi / (2 * kappa**2 * ee)) ** (1 / 3)
        # Q = (delta / (2.79e-4 dstar sum^(1/3)))^1.5 in N with delta in mm.
        k_harris = (1.0 / (2.79e-4 * dstar * rho_mm.sum() ** (1 / 3))) ** 1.5 * (1e3) ** 1.5
        assert_rel(k, k_harris, 0.01, f"K_{race} vs Harris")
    assert 3e10 < float(b.inner_hertz_constant) < float(b.outer_hertz_constant) < 6e10


def test_hertz_constant_differentiable_in_geometry(paper_bearing):
    import equinox as eqx

    def k_of_d(d):
        return eqx.tree_at(lambda b: b.ball_diameter, paper_bearing, d).inner_hertz_constant

    d0 = paper_bearing.ball_diameter
    assert_rel(jax.grad(k_of_d)(d0), central_difference(k_of_d, d0, 1e-8), 1e-6, "dK/dD")
    assert jnp.isfinite(jax.grad(k_of_d)(d0))


@pytest.mark.parametrize("f_rho", [0.05, 0.5, 0.92, 0.99])
def test_ellipticity_second_derivative_against_central_difference(f_rho):
    """d2 kappa / dF2 by the recursive implicit rule equals a central difference of the first
    derivative (the one-live-Newton-step idiom was 42-59 % off here)."""
    d1 = jax.grad(bji.ellipticity)
    d2 = float(jax.grad(d1)(f_rho))
    h = 1e-5 * f_rho
    fd = (float(d1(f_rho + h)) - float(d1(f_rho - h))) / (2 * h)
    assert abs(d2 - fd) <= 1e-5 * abs(fd), (d2, fd)

"""Operating points converge everywhere a solution exists (or fail with a true reason): maps of
the paper's bearing, random angular-contact bearings, zero clearance, second derivatives, the
result codes and the throw= policy, and refused inputs."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.optimize import brentq

import bearingjax as bj
import bearingjax.internal as bji
from bearingjax import _bearing
from bearingjax._operating_point import _map, convergence_map
from bearingjax._results import code_names
from bearingjax._rotor import check_spindle

LOADS = np.sort(np.append(np.geomspace(20.0, 50e3, 10), 1e3))
SPEEDS = np.array([0.0, 1.0, 1000.0, 2000.0, 2500.0, 5000.0, 9000.0, 15000.0, 30000.0])
# One compiled map per flag combination (~20-70 s each on the loaded 2-core machine): the
# paper's case runs by default, the others with the slow tests.
FLAGS = [
    (True, True),
    pytest.param(True, False, marks=pytest.mark.slow),
    pytest.param(False, False, marks=pytest.mark.slow),
]


def _physics_checks(m, bearing_d, centrifugal, where=""):
    """Checks on every converged point of a map `m` (arrays of one shape)."""
    ok = m["success"]
    p = np.broadcast_to(
        m["axial_loads"].reshape(m["axial_loads"].shape + (1,) * (ok.ndim - m["axial_loads"].ndim)),
        ok.shape,
    )
    f = m["shaft_frequency_hz"]
    # The load is carried, the ball force balances hold.
    np.testing.assert_allclose(m["axial_load_n"][ok], p[ok], rtol=1e-8, err_msg=where)
    assert np.all(m["residual_n"][ok] < 1e-9 * np.maximum(p[ok], 1e3)), where
    assert np.all(m["inner_deflection_m"][ok] > 0) and np.all(m["outer_deflection_m"][ok] > 0)
    moving = ok & (f > 0)
    fc = m["cage_frequency_hz"]
    assert np.all((fc[moving] > 0) & (fc[moving] < f[moving])), where
    ai, ao = m["inner_contact_angle_deg"], m["outer_contact_angle_deg"]
    if centrifugal:
        # F_c pushes the ball outward: the inner contact angle is the larger.
        assert np.all(ai[moving] >= ao[moving] - 1e-9), where
    else:
        np.testing.assert_allclose(ai[ok], ao[ok], atol=1e-6, err_msg=where)
    # Low-speed limit: f_c -> (f/2)(1 - D cos(alpha)/d_m) at the loaded angle.
    slow = ok & (f > 0) & (f < 0.02)
    alpha = np.radians(ai[slow])
    classic = 0.5 * f[slow] * (1 - bearing_d[slow] * np.cos(alpha) / m["pitch_diameter_m"][slow])
    np.testing.assert_allclose(fc[slow], classic, rtol=1e-5, err_msg=where)
    return int(slow.sum())


@pytest.mark.parametrize("centrifugal, gyroscopic", FLAGS)
def test_paper_bearing_map_converges(paper_bearing, centrifugal, gyroscopic):
    m = convergence_map(
        paper_bearing, LOADS, SPEEDS, centrifugal=centrifugal, gyroscopic=gyroscopic
    )
    # Under a pure axial load in force mode an equilibrium exists everywhere (the load per ball
    # is P/Z > 0 through both contacts): every point must converge.
    assert np.all(m["success"]), {
        k: int(v) for k, v in zip(*np.unique(m["result"], return_counts=True))
    }
    d = np.full(m["success"].shape, float(paper_bearing.ball_diameter))
    assert _physics_checks(m, d, centrifugal, f"flags {centrifugal, gyroscopic}") == len(LOADS)
    # The independent solution at 1 kN, 2000 rpm (F_c and M_G on).
    if centrifugal and gyroscopic:
        i, j = list(LOADS).index(1e3), list(SPEEDS).index(2000.0)
        np.testing.assert_allclose(m["inner_contact_angle_deg"][i, j], 43.21, atol=5e-3)
        np.testing.assert_allclose(m["outer_contact_angle_deg"][i, j], 31.98, atol=5e-3)
        np.testing.assert_allclose(m["cage_frequency_hz"][i, j], 14.652, atol=5e-4)


def _random_bearings(n, seed=0):
    """`n` valid random angular-contact bearings with loads and speeds."""
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        z = int(rng.integers(7, 26))
        dm = rng.uniform(20.0, 200.0)  # mm
        d = dm * min(0.3, 0.9 * np.sin(np.pi / z)) * rng.uniform(0.4, 1.0)
        ri, ro = d * rng.uniform(0.505, 0.56), d * rng.uniform(0.505, 0.56)
        a0 = np.radians(rng.uniform(0.0, 45.0))
        pd = 2 * (ri + ro - d) * (1 - np.cos(a0))
        b = bj.BallBearing.from_mm(z, d, dm, ri, ro, pd)
        load = z * d**2 * 10 ** rng.uniform(-2.0, 1.0)  # N, light to heavy
        rpm = rng.uniform(0.0, 2.5e6 / dm)  # DN up to 2.5e6 mm rpm
        out.append((b, load, rpm))
    return out


@pytest.mark.slow  # ~170 s on the loaded 2-core machine (one compiled batch of 300)
def test_random_bearings_converge():
    cases = _random_bearings(300)
    # The centred problem depends on Z only through the load per ball P / Z, so every bearing
    # runs as one batch with a common (static) ball count: load P * 7 / Z. Each bearing was
    # validated with its own Z above.
    base = bj.BallBearing.from_mm(7, 10.0, 100.0, 5.2, 5.2, 0.1)  # any valid 7-ball bearing
    names = (
        "ball_diameter",
        "pitch_diameter",
        "inner_groove_radius",
        "outer_groove_radius",
        "diametral_clearance",
    )
    stacked = [jnp.asarray([float(getattr(c[0], k)) for c in cases]) for k in names]
    mat = [jnp.full(len(cases), float(x)) for x in jax.tree_util.tree_leaves(base.material)]
    batch = eqx.tree_at(
        lambda b: [getattr(b, k) for k in names] + jax.tree_util.tree_leaves(b.material),
        base,
        stacked + mat,
    )
    loads = jnp.asarray([c[1] * 7 / c[0].n_balls for c in cases])
    speeds = jnp.asarray([c[2] * 2 * np.pi / 60 for c in cases])
    for centrifugal, gyroscopic in [(True, True)]:
        out = jax.vmap(
            lambda b, p, w: _map(
                b,
                p[None],
                w[None],
                centrifugal=centrifugal,
                gyroscopic=gyroscopic,
                rotating="inner",
                preload_mode="force",
            )
        )(batch, loads, speeds)
        m = {k: np.asarray(v)[:, 0, 0] for k, v in out.items() if k != "result"}
        m["result"] = code_names(out["result"])[:, 0, 0]
        m["success"] = m["result"] == "successful"
        m["axial_loads"] = np.asarray(loads)
        counts = dict(zip(*np.unique(m["result"], return_counts=True)))
        # Every failure has a true reason: the preload cannot be carried with an inner contact
        # angle below 90 deg (F_c at light preload pushes the ball radially beyond the inner
        # groove centre: the bracket's residual is positive at both ends, checked on the
        # pressed ball directly) -- and it is a light-preload, high-speed case.
        assert set(counts) <= {"successful", "preload_not_carried"}, counts
        assert counts["successful"] >= 0.95 * len(cases), counts
        for k in np.flatnonzero(~m["success"]):
            b, p, rpm = cases[k]
            args = (jnp.asarray(p), bji.context_from_bearing(b, rpm * np.pi / 30, 0.0), b)
            for a in (1e-3, 0.5 * np.pi - 1e-3, 0.5 * np.pi - 1e-6):
                assert float(_bearing._preload_residual(jnp.asarray(a), args)) > 0, (k, a)
            fc = float(_bearing._pressed_ball(jnp.asarray(1.5), *args).centrifugal_force)
            assert fc > 2 * p / b.n_balls, (k, fc, p / b.n_balls)
        _physics_checks(m, np.asarray(stacked[0]), centrifugal, "random bearings")


def _hertz_deflection_sum(b, p):
    """Independent zero-speed solution (numpy/scipy): both contacts on the line of the groove
    centres, springs in series, ``P = Z K (|Delta| - A)^1.5 dz / |Delta|``, ``|Delta|^2 =
    (A cos(alpha_0))^2 + dz^2``; returns dz (m)."""
    a = float(b.curvature_centre_distance)
    dr = a * np.cos(float(b.free_contact_angle))
    k_i, k_o = float(b.inner_hertz_constant), float(b.outer_hertz_constant)
    k = (k_i ** (-2 / 3) + k_o ** (-2 / 3)) ** -1.5

    def g(dz):
        dist = np.hypot(dr, dz)
        return b.n_balls * k * max(dist - a, 0.0) ** 1.5 * dz / dist - p

    return brentq(g, 1e-9, a, xtol=1e-18, rtol=1e-14)


def test_zero_clearance_deep_groove():
    b = bj.BallBearing.from_mm(16, 22.23, 125.26, 11.63, 11.63, 0.0)
    assert float(b.free_contact_angle) == 0.0
    for p in (100.0, 1000.0):
        op = bj.operating_point(b, p, 0.0)
        np.testing.assert_allclose(float(op.axial_offset), _hertz_deflection_sum(b, p), rtol=1e-9)
        np.testing.assert_allclose(float(op.axial_load), p, rtol=1e-10)
    # and at speed with F_c and M_G
    op = bj.operating_point(b, 1000.0, 10000.0)
    assert float(op.inner_contact_angle) > float(op.outer_contact_angle) > 0


@pytest.mark.slow
def test_preload_offset_second_derivatives(paper_bearing):
    # e(P, Omega, d_m) at 10 kN, 10000 rpm: d2e from the recursive implicit rule against central
    # differences of the (implicit) first derivative.
    def e(theta):
        b = eqx.tree_at(lambda b: b.pitch_diameter, paper_bearing, theta[2])
        return bji.preload_offset(b, theta[0], theta[1])

    theta = jnp.asarray([10e3, 10000 * 2 * np.pi / 60, float(paper_bearing.pitch_diameter)])
    grad = jax.jit(jax.grad(e))
    hess = np.asarray(jax.jit(jax.hessian(e))(theta))
    fd = np.zeros((3, 3))
    for i, h in enumerate(np.asarray(theta) * 1e-4):
        dt = jnp.zeros(3).at[i].set(h)
        fd[:, i] = np.asarray(grad(theta + dt) - grad(theta - dt)) / (2 * h)
    # every entry to 1e-5 of its natural scale sqrt(|H_ii H_jj|) (the units differ)
    scale = np.sqrt(np.outer(np.abs(np.diag(hess)), np.abs(np.diag(hess))))
    assert np.all(np.abs(hess - fd) <= 1e-5 * scale), (hess, fd)
    assert np.all(np.abs(np.diag(hess) - np.diag(fd)) <= 1e-5 * np.abs(np.diag(fd)))
    # the value: e'' w.r.t. the load by finite differences -1.55e-12 m/N^2
    np.testing.assert_allclose(hess[0, 0], -1.55e-12, rtol=0.02)


@pytest.mark.slow
def test_codes_under_vmap_and_throw(paper_bearing):
    # throw=False: one code per sample under vmap (a negative load cannot be carried).
    f = jax.jit(
        jax.vmap(lambda p: bj.operating_point(paper_bearing, p, 5000.0, throw=False).result)
    )
    codes = code_names(f(jnp.asarray([1e3, -1e3, 5e3])))
    assert list(codes) == ["successful", "preload_not_carried", "successful"]
    # jit with throw=True raises at run time, naming the reason.
    g = jax.jit(lambda p: bj.operating_point(paper_bearing, p, 5000.0).axial_offset)
    assert np.isfinite(float(g(jnp.asarray(1e3))))
    with pytest.raises(Exception, match="cannot be carried"):
        jax.block_until_ready(g(jnp.asarray(-1e3)))
    # The shared spindle check, per sample: a 60 um radial push unloads balls (no F_c).
    still = bj.presets.jang_jeong_2004(centrifugal=False, gyroscopic=False)
    qs = jnp.asarray([[0.0] * 5, [60e-6, 0, 0, 0, 0]])
    res = jax.jit(jax.vmap(lambda q: check_spindle(still, q).result))(qs)
    assert list(code_names(res)) == ["successful", "contact_lost"]
    # contact_lost is true: the pushed bearing has balls with an open inner contact.
    eq = check_spindle(still, qs[1])
    assert np.any(np.asarray(eq.balls[0].inner_deflection) <= 0) or np.any(
        np.asarray(eq.balls[1].inner_deflection) <= 0
    )
    assert bool(np.all(np.asarray(eq.balls[0].converged)))


@pytest.mark.slow  # 15 s of compiles
def test_natural_frequencies_without_equilibrium(paper_spindle):
    still = bj.presets.jang_jeong_2004(centrifugal=False, gyroscopic=False)
    loose = (-1e-4, -1e-4)  # groove centres 0.1 mm closer axially: no ball touches both races
    with pytest.raises(bj.SolverError, match="lost contact") as info:
        bj.natural_frequencies(still, offsets=loose)
    assert info.value.result == bj.RESULTS.contact_lost
    modes = bj.natural_frequencies(still, offsets=loose, throw=False)
    assert len(modes) == 0 and modes.result == bj.RESULTS.contact_lost
    ok = bj.natural_frequencies(still, throw=False)
    assert ok.success and len(ok) == 4


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda b: bj.BallBearing.from_mm(np.int64(16), 22.23, 125.26, 11.63, 11.63, 0.43), None),
        (lambda b: bj.BallBearing.from_mm(16.5, 22.23, 125.26, 11.63, 11.63, 0.43), "n_balls"),
        (lambda b: bj.BallBearing.from_mm(True, 22.23, 125.26, 11.63, 11.63, 0.43), "n_balls"),
        (
            lambda b: bj.BallBearing.from_mm(16, 22.23, np.inf, 11.63, 11.63, 0.43),
            "pitch_diameter .* must be finite",
        ),
        (
            lambda b: bj.BallBearing.from_mm(16, 22.23, 125.26, np.inf, 11.63, 0.43),
            "inner_groove_radius .* must be finite",
        ),
        (
            lambda b: bj.BallBearing.from_mm(16, 22.23, 125.26, 11.63, 11.63, np.nan),
            "diametral_clearance",
        ),
        (lambda b: bj.Material(density=np.inf), "density .* must be finite"),
        (lambda b: bj.Rotor(mass=np.inf, transverse_inertia=1.0, polar_inertia=1.0), "mass"),
        (
            lambda b: bj.Rotor(mass="1", transverse_inertia=1.0, polar_inertia=1.0),
            "mass .* must be a real number",
        ),
        (lambda b: bj.presets.jang_jeong_2004(centrifugal="no"), "centrifugal must be True or"),
        (
            lambda b: bj.Spindle.two_bearing(
                bj.presets.jang_jeong_2004_rotor(), b, 0.08, 1e4, np.inf
            ),
            "speed",
        ),
        (lambda b: bj.operating_point(b, 1e3, "1000"), "speed_rpm must be a real number"),
        (lambda b: bj.operating_point(b, "1000", 1e3), r"axial_load \(N\) must be a real"),
        (lambda b: bj.operating_point(b, np.inf, 1e3), r"axial_load \(N\) = inf"),
        (lambda b: bj.operating_point(b, 1e3, 1e3, gyroscopic="no"), "gyroscopic must be True"),
        (lambda b: bj.operating_point(b, 1e3, 1e3, throw="yes"), "throw must be True"),
        (
            lambda b: bj.operating_point(bj.presets.jang_jeong_2004(), 1e3, 1e3),
            "bearing must be a BallBearing",
        ),
        (lambda b: bj.natural_frequencies(b), "spindle must be a Spindle"),
        (lambda b: bj.spindle_operating_point(b), "spindle must be a Spindle"),
    ],
)
def test_bad_inputs_are_refused(paper_bearing, call, match):
    if match is None:  # accepted
        assert call(paper_bearing).n_balls == 16
        assert isinstance(call(paper_bearing).n_balls, int)
        return
    with pytest.raises(ValueError, match=match):
        call(paper_bearing)

"""An independent numpy implementation of the model (Eqs 1-23), to check the JAX one against.

Private: the benchmarks (`experiments/benchmark_*.py`) time it and `tests/test_reference.py`
holds `bearingjax.vector_field` and `bearingjax.bearing_loads_at` to it. It shares no code
with the library: it reads only the *inputs* (the fields of `BallBearing`, `Rotor`,
`Spindle` and `Waviness`) and recomputes everything from them, from the paper's equations:

- geometry (Eqs 7-8, 18) and the Hertz constants of Eq 13 (exact Hertz theory with SciPy's
  complete elliptic integrals and a bracketed root for the ellipticity);
- the preload offset (a bracketed scalar root of `Z f_i sin(alpha_i) = P`), the operating
  point (cage and ball spin speed of the centred rotor) and the rotor stiffness (complex-step
  derivative of the loads, so exact to round-off) for the damping `C = c diag(K)`;
- waviness (Eqs 1-6) and oversize (Eq 9), the groove-centre distances of Eq 10 with both races
  entering as differences `p_i - p_o` and `q_i - q_o` (the outer groove centre is displaced
  along the local `+r`, `+z` axes by `(p_o, q_o)`);
- every ball's equilibrium (Eqs 11-20) by Newton's method vectorised over all balls of all
  bearings, with the exact 2x2 Jacobian by complex step, iterated to convergence;
- race control per bearing (Eq 20's outer-race control, or inner-race control, where
  `lambda_i = 2`, `lambda_o = 0` and `tan(zeta) = d_m sin(alpha_i) / (d_m cos(alpha_i) - D)`),
  Eq 12 written with both `lambda` terms;
- the loads on the rotor (Eqs 21-22, inner ring on the rotor; the friction `2 M_G / D` at the
  inner contact point under inner-race control) and the scaled
  state `y = (q / s, q' / (s w0))` of `bearingjax.vector_field` (Eq 23 with the corrected
  gyroscopic term `I_p Omega`).

Conventions that the library chose where the paper is silent or ambiguous, and that this
module follows so that the two can be compared: the signed ball speed of Eq 17 in Eq 15;
`d_m = 2 (R_o + X_r)` with the nominal `R_o` (Eq 18); the moment levers of Eq 22 at the
nominal groove centre (without waviness); race angles `psi_j - omega_race t`; ball spin angle
`|omega_b0| t` and azimuths `psi_j = omega_c0 t + 2 pi (j-1)/Z` at the centred operating
point. The rotor carries the inner rings (the paper's case) or the outer rings.

numpy only at import; SciPy (a dev dependency) is imported inside the functions that need it.
"""

import numpy as np

Q_SCALE = 1e-6  # m (or rad) per unit of the scaled displacement
W0 = 2.0 * np.pi * 1e3  # rad/s: rates are scaled by Q_SCALE * W0
TOLERANCE = 1e-9  # ball force balance, relative to the force scale (as the library flags it)
_H = 1e-30  # complex step (scaled units, u ~ 1): derivatives exact to round-off


def _f(x) -> float:
    return float(np.asarray(x))


# ---- Hertz contact (Eq 13) ---------------------------------------------------------------------
def ellipticity(curvature_difference: float) -> float:
    """`kappa = a / b` solving `F(rho) = ((k^2 + 1) E - 2 K) / ((k^2 - 1) E)`,
    `m = 1 - 1/k^2`."""
    from scipy.optimize import brentq
    from scipy.special import ellipe, ellipk

    def g(u):
        k2 = np.exp(2.0 * u)
        m = 1.0 - 1.0 / k2
        e = ellipe(m)
        return ((k2 + 1.0) * e - 2.0 * ellipk(m)) / ((k2 - 1.0) * e) - curvature_difference

    return float(np.exp(brentq(g, 1e-6, 12.0, xtol=1e-15, rtol=4 * np.finfo(float).eps)))


def hertz_constant(ball_diameter, groove_radius, pitch_diameter, contact_angle, race, e_prime):
    """`K` (N/m^1.5) of `Q = K delta^1.5` for a ball on the inner or outer raceway."""
    from scipy.special import ellipe, ellipk

    d = ball_diameter
    gamma = d * np.cos(contact_angle) / pitch_diameter
    circ = (
        (2.0 / d) * gamma / (1.0 - gamma) if race == "inner" else -(2.0 / d) * gamma / (1.0 + gamma)
    )
    rho = np.array([2.0 / d, 2.0 / d, circ, -1.0 / groove_radius])
    sum_rho = rho.sum()
    f_rho = abs((rho[0] - rho[1] + rho[2] - rho[3]) / sum_rho)
    kappa = ellipticity(f_rho)
    m = 1.0 - 1.0 / kappa**2
    delta_star = (2.0 * ellipk(m) / np.pi) * (np.pi / (2.0 * kappa**2 * ellipe(m))) ** (1.0 / 3.0)
    return float((e_prime / 3.0) * (2.0 / delta_star) ** 1.5 / np.sqrt(sum_rho))


class Geometry:
    """Plain-float geometry of one `BallBearing` (SI), recomputed from its fields."""

    def __init__(self, bearing):
        self.n = int(bearing.n_balls)
        self.D = d = _f(bearing.ball_diameter)
        self.dm = dm = _f(bearing.pitch_diameter)
        self.r_i, self.r_o = _f(bearing.inner_groove_radius), _f(bearing.outer_groove_radius)
        pd = _f(bearing.diametral_clearance)
        mat = bearing.material
        e, nu, rho = _f(mat.youngs_modulus), _f(mat.poisson_ratio), _f(mat.density)
        self.A = self.r_i + self.r_o - d
        self.alpha0 = float(np.arccos(1.0 - pd / (2.0 * self.A)))
        self.l_i, self.l_o = self.r_i - 0.5 * d, self.r_o - 0.5 * d  # Eq 9
        self.R_i = 0.5 * dm + self.l_i * np.cos(self.alpha0)  # Eq 7
        self.R_o = 0.5 * dm - self.l_o * np.cos(self.alpha0)  # Eq 8
        self.mass = rho * np.pi * d**3 / 6.0
        self.inertia = self.mass * d**2 / 10.0
        ep = e / (1.0 - nu**2)
        self.K_i = hertz_constant(d, self.r_i, dm, self.alpha0, "inner", ep)
        self.K_o = hertz_constant(d, self.r_o, dm, self.alpha0, "outer", ep)
        self.force_scale = self.K_i * (0.01 * self.A) ** 1.5
        self.inner_control = 1.0 if bearing.race_control == "inner" else 0.0


class BallConstants:
    """Constants of the ball equilibrium, scalars or arrays broadcastable to the balls."""

    def __init__(self, geoms, sizes, wi, wo, centrifugal=True, gyroscopic=True):
        def col(name):
            return np.concatenate([np.full(n, getattr(g, name)) for g, n in zip(geoms, sizes)])

        names = ("D", "R_o", "K_i", "K_o", "mass", "inertia", "A", "force_scale", "inner_control")
        for name in names:
            setattr(self, name, col(name))
        self.wi, self.wo = float(wi), float(wo)
        self.centrifugal, self.gyroscopic = bool(centrifugal), bool(gyroscopic)


# ---- one ball (Eqs 11-20) ----------------------------------------------------------------------
def _pos15(d):
    """`max(d, 0)^1.5`, complex-step safe (the sign is read from the real part)."""
    pos = np.real(d) > 0
    safe = np.where(pos, d, 1.0)
    return np.where(pos, safe * np.sqrt(safe), 0.0)


def ball_residual(x_r, x_z, dr, dz, l_i, l_o, c: BallConstants):
    """Force balance of Eq 12 at ball centre `(X_r, X_z)` (from the outer groove centre), with
    Eqs 11, 13-20 (race control per ball: `c.inner_control` 0 or 1). Real or complex arrays.
    Returns `(r_r, r_z, parts)`."""
    d = c.D
    len_o = np.sqrt(x_r * x_r + x_z * x_z)
    cos_o, sin_o = x_r / len_o, x_z / len_o  # Eq 19
    vr, vz = dr - x_r, dz - x_z
    len_i = np.sqrt(vr * vr + vz * vz)
    cos_i, sin_i = vr / len_i, vz / len_i
    delta_i, delta_o = len_i - l_i, len_o - l_o  # Eq 11
    f_i, f_o = c.K_i * _pos15(delta_i), c.K_o * _pos15(delta_o)  # Eq 13
    dm = 2.0 * (c.R_o + x_r)  # Eq 18
    # Eq 20: tan(zeta) = d_m sin(alpha_o) / (d_m cos(alpha_o) + D) (outer-race control), or
    # d_m sin(alpha_i) / (d_m cos(alpha_i) - D) (inner-race control).
    ic = c.inner_control
    zn = np.where(ic > 0, dm * sin_i, dm * sin_o)
    zd = np.where(ic > 0, dm * cos_i - d, dm * cos_o + d)
    hyp = np.sqrt(zn * zn + zd * zd)
    cz, sz = zd / hyp, zn / hyp
    c_iz = cos_i * cz + sin_i * sz  # cos(alpha_i - zeta)
    c_oz = cos_o * cz + sin_o * sz
    lever_i, lever_o = dm - d * cos_i, dm + d * cos_o
    ratio = (lever_o / lever_i) * (c_iz / c_oz)
    wc = (c.wi + c.wo * ratio) / (1.0 + ratio)  # Eq 16
    wb = (c.wo - c.wi) / (d * (c_iz / lever_i + c_oz / lever_o))  # Eq 17 (signed)
    fc = 0.5 * c.mass * dm * wc * wc if c.centrifugal else 0.0 * x_r  # Eq 14
    mg = c.inertia * wb * wc * sz if c.gyroscopic else 0.0 * x_r  # Eq 15
    lam_i, lam_o = 2.0 * ic, 2.0 * (1.0 - ic)  # Eq 20 and its inner-race counterpart
    r_z = f_i * sin_i - f_o * sin_o - lam_i * mg / d * cos_i + lam_o * mg / d * cos_o  # Eq 12
    r_r = f_i * cos_i - f_o * cos_o + lam_i * mg / d * sin_i - lam_o * mg / d * sin_o + fc
    parts = dict(
        r_r=r_r,
        r_z=r_z,
        f_i=f_i,
        f_o=f_o,
        cos_i=cos_i,
        sin_i=sin_i,
        cos_o=cos_o,
        sin_o=sin_o,
        delta_i=delta_i,
        delta_o=delta_o,
        len_i=len_i,
        len_o=len_o,
        fc=fc,
        mg=mg,
        wc=wc,
        wb=wb,
        dm=dm,
    )
    return r_r, r_z, parts


def _scaled(u_r, u_z, inp, c):
    r_r, r_z, _ = ball_residual(u_r * c.A, u_z * c.A, *inp, c)
    return r_r / c.force_scale, r_z / c.force_scale


def _residual_and_jacobian(u_r, u_z, inp, c):
    """Scaled residual and its exact Jacobian `(j_rr, j_rz, j_zr, j_zz)` by complex step.

    Real inputs: one complex evaluation of shape `(2, balls)`. Complex inputs (an outer
    complex step): the Jacobian at the real parts, the residual at the complex point."""
    cplx = any(np.iscomplexobj(v) for v in (u_r, u_z, *inp))
    ure, uze = np.real(u_r), np.real(u_z)
    inp_re = [np.real(v) for v in inp]
    pr, pz = np.array([[1j * _H], [0.0]]), np.array([[0.0], [1j * _H]])
    rr, rz = _scaled(ure + pr, uze + pz, inp_re, c)
    jac = (rr[0].imag / _H, rr[1].imag / _H, rz[0].imag / _H, rz[1].imag / _H)
    res = _scaled(u_r, u_z, inp, c) if cplx else (rr[0].real, rz[0].real)
    return res, jac


def contact_jacobian(u_r, u_z, inp, c):
    """Scaled residual and the analytic Jacobian of its Hertz-contact part only (real inputs):
    `-sum_c [k n n^T + (f / L)(I - n n^T)]`, `k = 1.5 K delta^0.5`."""
    a = c.A
    r_r, r_z, p = ball_residual(u_r * a, u_z * a, *inp, c)

    def part(k_h, delta, f, length, cs, sn):
        k = np.where(delta > 0, 1.5 * k_h * np.sqrt(np.maximum(delta, 0.0)), 0.0)
        t = f / length
        return k * cs * cs + t * sn * sn, (k - t) * cs * sn, k * sn * sn + t * cs * cs

    i_rr, i_rz, i_zz = part(c.K_i, p["delta_i"], p["f_i"], p["len_i"], p["cos_i"], p["sin_i"])
    o_rr, o_rz, o_zz = part(c.K_o, p["delta_o"], p["f_o"], p["len_o"], p["cos_o"], p["sin_o"])
    sa = -a / c.force_scale
    s = 1.0 / c.force_scale
    return (r_r * s, r_z * s), (
        sa * (i_rr + o_rr),
        sa * (i_rz + o_rz),
        sa * (i_rz + o_rz),
        sa * (i_zz + o_zz),
    )


def initial_guess(inp, c):
    """Ball centre on the line of the groove centres, the overlap shared by Hertz stiffness
    (with centrifugal force, at least the outer deflection that carries F_c alone)."""
    dr, dz, l_i, l_o = inp
    dist = np.sqrt(dr * dr + dz * dz)
    overlap = np.maximum(np.real(dist - l_i - l_o), 0.0)
    delta_o = overlap / (1.0 + (c.K_o / c.K_i) ** (2.0 / 3.0))
    if c.centrifugal:
        fc0 = c.mass * c.R_o * (0.5 * (c.wi + c.wo)) ** 2
        delta_o = np.maximum(delta_o, (fc0 / c.K_o) ** (2.0 / 3.0))
    scale = (l_o + delta_o) / dist
    return dr * scale, dz * scale


def solve_balls(inp, c: BallConstants, guess=None, steps=None, jacobian="exact", correction=None):
    """Equilibrium of every ball (Eqs 11-20) by Newton's method, vectorised over the balls.

    **Arguments:**

    - `inp`: `(delta_r, delta_z, l_i, l_o)` arrays (m), real or complex (complex step).
    - `c`: `BallConstants`.
    - `guess`: `(x_r, x_z)` start (m); default `initial_guess`.
    - `steps`: None iterates to convergence (at most 60 steps); an int takes that many.
    - `jacobian`: `"exact"` (complex step) or `"corrected"` (analytic contact part plus the
      constant `correction`, the library's vector-field algorithm, for like-for-like timing).

    **Returns:** `(x_r, x_z, parts, converged)`.
    """
    a = c.A
    x_r, x_z = initial_guess(inp, c) if guess is None else guess
    u_r, u_z = x_r / a, x_z / a
    for k in range(60 if steps is None else steps):
        if jacobian == "exact":
            (r_r, r_z), (j_rr, j_rz, j_zr, j_zz) = _residual_and_jacobian(u_r, u_z, inp, c)
        else:
            (r_r, r_z), j = contact_jacobian(u_r, u_z, inp, c)
            j_rr, j_rz, j_zr, j_zz = (x + y for x, y in zip(j, correction))
            j_rr, j_zz = j_rr + 1e-12, j_zz + 1e-12
        inv_det = 1.0 / (j_rr * j_zz - j_rz * j_zr)
        d_r = (j_zz * r_r - j_rz * r_z) * inv_det
        d_z = (j_rr * r_z - j_zr * r_r) * inv_det
        u_r, u_z = u_r - d_r, u_z - d_z
        if steps is None and k > 0 and np.max(np.abs(np.real(d_r)) + np.abs(np.real(d_z))) < 1e-14:
            break
    r_r, r_z, parts = ball_residual(u_r * a, u_z * a, *inp, c)
    tol = TOLERANCE * c.force_scale
    ok = bool(np.all((np.abs(np.real(r_r)) < tol) & (np.abs(np.real(r_z)) < tol)))
    return u_r * a, u_z * a, parts, ok


# ---- waviness (Eqs 1-6, 9) ---------------------------------------------------------------------
class WavinessData:
    """Numpy copy of one bearing's `Waviness` (orders, amplitudes, phases)."""

    RACES = ("inner_radial", "outer_radial", "inner_axial", "outer_axial")

    def __init__(self, w, n_balls):
        self.races = {}
        self.balls = None
        self.oversize = np.zeros(n_balls)
        if w is None:
            return
        for name in self.RACES:
            r = getattr(w, name)
            if r.orders:
                self.races[name] = (
                    np.asarray(r.orders, float),
                    np.asarray(r.amplitudes, float),
                    np.asarray(r.phases, float),
                )
        if w.balls.orders:
            self.balls = (
                np.asarray(w.balls.orders, float),
                np.asarray(w.balls.amplitudes, float),
                np.asarray(w.balls.phases, float),
            )
        self.oversize = np.asarray(w.oversize, float)

    def at(self, psi, t, wi, wo, spin):
        """`{p_i, p_o, q_i, q_o, w_i, w_o, h}` (m) for ball azimuths `psi` at time `t`."""
        z = psi.shape[0]
        out = dict(
            inner_radial=np.zeros(z),
            outer_radial=np.zeros(z),
            inner_axial=np.zeros(z),
            outer_axial=np.zeros(z),
        )
        for name, (order, amp, ph) in self.races.items():
            # Eqs 1-4: A cos(-l (w_race - w_c) t + 2 pi l (j-1)/Z + alpha) = A cos(l (psi_j -
            # w_race t) + alpha), with psi_j = w_c t + 2 pi (j-1)/Z.
            w_race = wi if name.startswith("inner") else wo
            out[name] = np.cos(order * (psi - w_race * t)[:, None] + ph) @ amp
        if self.balls is None:
            out["ball_inner"] = out["ball_outer"] = np.zeros(z)
        else:
            order, amp, ph = self.balls
            # Eqs 5-6: the outer contact is half a ball turn (pi / omega_b) ahead.
            out["ball_inner"] = np.sum(amp * np.cos(order * spin * t + ph), axis=-1)
            out["ball_outer"] = np.sum(
                amp * np.cos(order * spin * (t + np.pi / spin) + ph), axis=-1
            )
        out["oversize"] = self.oversize
        return out


# ---- the rotor (Eqs 10, 21-23) -----------------------------------------------------------------
class ReferenceRotor:
    """The spindle's loads and scaled right-hand side, in numpy, from the inputs alone.

    **Arguments:**

    - `spindle`: a `bearingjax.Spindle` (inner or outer rings on the rotor).
    - `wavinesses`: one `Waviness` (or None) per bearing, or None.
    - `numerical_damping`: `c` of `C = c diag(K)` on the translations (s).
    - `damping`: optional extra 5x5 damping matrix.
    - `newton_steps`: None iterates every ball solve to convergence; an int fixes the steps
      (from the linear prediction about the operating point; the benchmark's fast setting).

    Attributes: `offsets` (m), `cage_speeds`, `spin_speeds` (rad/s), `stiffness` (5x5),
    `damping`, `mass`, `gyro`; `unconverged_calls` counts load evaluations whose ball solve
    missed the tolerance; `last_residual` is the largest force-balance residual of the last
    ball solve (`|r_r| + |r_z|`, in units of the force scale).
    """

    def __init__(
        self, spindle, wavinesses=None, numerical_damping=1e-5, damping=None, newton_steps=None
    ):
        self.rotating = str(spindle.rotating)
        self.geoms = [Geometry(b) for b in spindle.bearings]
        self.sizes = [g.n for g in self.geoms]
        self.nb = len(self.geoms)
        self.speed = _f(spindle.speed)
        # The rotor carries the inner rings (the paper's case) or the outer rings.
        self.wi, self.wo = (self.speed, 0.0) if self.rotating == "inner" else (0.0, self.speed)
        self.positions = [_f(p) for p in spindle.positions]
        self.signs = [float(s) for s in spindle.contact_signs]
        self.flags = (bool(spindle.centrifugal), bool(spindle.gyroscopic))
        self.newton_steps = newton_steps
        self.unconverged_calls = 0
        preload = self.preload = _f(spindle.preload)
        pre_speed = self.speed if spindle.preload_mode == "force" else 0.0
        self.offsets = [
            preload_offset(g, preload, pre_speed, *self.flags, rotating=self.rotating)
            for g in self.geoms
        ]
        # Operating point: the centred rotor, every ball alike.
        self.cage_speeds, self.spin_speeds, x0, self.sens, corr = [], [], [], [], []
        for g, e in zip(self.geoms, self.offsets):
            c1 = BallConstants([g], [1], self.wi, self.wo, *self.flags)
            d0 = _centred_inputs(g, e)
            x_r, x_z, p, ok = solve_balls(d0, c1)
            if not ok:
                raise RuntimeError("numpy reference: the operating point did not converge")
            self.cage_speeds.append(float(p["wc"][0]))
            self.spin_speeds.append(abs(float(p["wb"][0])))
            x0.append((float(x_r[0]), float(x_z[0])))
            self.sens.append(_ball_sensitivity(d0, c1, (x_r, x_z)))
            ur, uz = x_r / g.A, x_z / g.A
            _, je = _residual_and_jacobian(ur, uz, d0, c1)
            _, jc = contact_jacobian(ur, uz, d0, c1)
            corr.append([float(a[0] - b[0]) for a, b in zip(je, jc)])
        self.c = BallConstants(self.geoms, self.sizes, self.wi, self.wo, *self.flags)
        self.waviness = [
            WavinessData(None if wavinesses is None else wavinesses[k], n)
            for k, n in enumerate(self.sizes)
        ]
        rep = lambda vals: np.concatenate([np.full(n, v) for v, n in zip(vals, self.sizes)])  # noqa: E731
        self._phi = np.concatenate([2.0 * np.pi * np.arange(n) / n for n in self.sizes])
        self._cage = rep(self.cage_speeds)
        self._bearing = rep(range(self.nb)).astype(int)
        for name, vals in dict(
            position=self.positions,
            sign=self.signs,
            dz0=[g.A * np.sin(g.alpha0) + e for g, e in zip(self.geoms, self.offsets)],
            R_i=[g.R_i for g in self.geoms],
            R_o=[g.R_o for g in self.geoms],
            r_i=[g.r_i for g in self.geoms],
            r_o=[g.r_o for g in self.geoms],
            D=[g.D for g in self.geoms],
        ).items():
            setattr(self, "_" + name, rep(vals))
        self._x0 = np.stack([rep([x[0] for x in x0]), rep([x[1] for x in x0])])
        self._sens = np.concatenate(
            [np.broadcast_to(s, (n, 2, 4)) for s, n in zip(self.sens, self.sizes)]
        )
        d0s = [_centred_inputs(g, e) for g, e in zip(self.geoms, self.offsets)]
        self._d0 = np.stack([rep([float(d[i][0]) for d in d0s]) for i in range(4)])
        self._corr = tuple(rep([cr[i] for cr in corr]) for i in range(4))
        self._starts = np.concatenate([[0], np.cumsum(self.sizes)[:-1]])
        # Rotor (Eq 23, corrected gyroscopic term) and damping.
        rot = spindle.rotor
        m, it, ip = _f(rot.mass), _f(rot.transverse_inertia), _f(rot.polar_inertia)
        self.mass = np.diag([m, m, m, it, it])
        self.gyro = np.zeros((5, 5))
        self.gyro[3, 4], self.gyro[4, 3] = ip * self.speed, -ip * self.speed
        self.stiffness = self._stiffness()
        c_num = float(numerical_damping)
        self.damping = np.diag(np.concatenate([c_num * np.diag(self.stiffness)[:3], np.zeros(2)]))
        if damping is not None:
            self.damping = self.damping + np.asarray(damping, float)
        self._mass_inv = np.linalg.inv(self.mass)
        self._gc = self.gyro + self.damping
        # External loads, recomputed from their fields: constant point loads (force F at
        # station z_s has the moment r x F, r = (0, 0, z_s)) and unbalances (m e, z_s, phase).
        self._constant = np.zeros(5)
        self._unbalance = []
        for ld in getattr(spindle, "loads", ()):
            if hasattr(ld, "mass_eccentricity"):
                self._unbalance.append((_f(ld.mass_eccentricity), _f(ld.station), _f(ld.phase)))
            else:
                f = np.asarray(ld.force, float)
                zs = _f(ld.station)
                mom = np.asarray(ld.moment, float)
                r = np.array([0.0, 0.0, zs])
                m_xyz = np.cross(r, f)
                self._constant += np.array([f[0], f[1], f[2], m_xyz[0] + mom[0], m_xyz[1] + mom[1]])
        if sum(self.signs) != 0:
            # Unopposed bearings (a tandem pair, a single bearing on a rig): the thrust that
            # holds the centred rotor, from this model's own ball loads there.
            lo, _ = self.loads(0.0, np.zeros(5), waviness=False, steps=None, start="warm")
            self._constant[2] -= lo.sum(axis=0)[2]

    @classmethod
    def from_model(cls, model, wavinesses=None, **kw):
        """The reference for a `bearingjax.RotorModel`: its spindle and numerical damping.
        (Extra damping: pass `damping`; the model's total damping matrix mixes it with its own
        stiffness, which this class recomputes.)"""
        return cls(model.spindle, wavinesses, numerical_damping=_f(model.numerical_damping), **kw)

    # -- Eq 10 -----------------------------------------------------------------------------------
    def ball_inputs(self, t, q, waviness=True):
        """`(delta_r, delta_z, l_i, l_o)` of every ball and `(cos psi, sin psi)` at time `t`,
        rotor displacement `q` (m, rad; may be complex)."""
        psi = self._cage * t + self._phi
        c, s = np.cos(psi), np.sin(psi)
        keys = (
            "inner_radial",
            "outer_radial",
            "inner_axial",
            "outer_axial",
            "ball_inner",
            "ball_outer",
            "oversize",
        )
        p = dict.fromkeys(keys, 0.0)
        if waviness and any(
            w.races or w.balls is not None or np.any(w.oversize != 0) for w in self.waviness
        ):
            p = {k: np.zeros(psi.shape) for k in keys}
            for k, w in enumerate(self.waviness):
                sl = slice(self._starts[k], self._starts[k] + self.sizes[k])
                for key, v in w.at(psi[sl], t, self.wi, self.wo, self.spin_speeds[k]).items():
                    p[key][sl] = v
        x, y, z, tx, ty = q
        sign = self._sign
        # Groove centres (global frame), displaced by the race waviness along local +r, +z:
        # inner (R_i + p_i, z_k + s (dz0/2 + q_i)), outer (R_o + p_o, z_k - s (dz0/2 - q_o)).
        rad_i = self._R_i + p["inner_radial"]
        rad_o = self._R_o + p["outer_radial"]
        ax_i = self._position + sign * (0.5 * self._dz0 + p["inner_axial"])
        ax_o = self._position - sign * (0.5 * self._dz0 - p["outer_axial"])
        # Small rigid motion u = (x, y, z) + theta x r of the groove centre the rotor carries
        # (the inner one, or the outer one for outer-ring rotation).
        tilt = ty * c - tx * s
        if self.rotating == "inner":
            u_r, u_z = x * c + y * s + ax_i * tilt, z - rad_i * tilt
        else:
            u_r, u_z = -(x * c + y * s + ax_o * tilt), -(z - rad_o * tilt)
        delta_r = rad_i - rad_o + u_r
        delta_z = sign * (ax_i + u_z - ax_o)  # local axial: s_k times the global distance
        d_eff = self._D + p["oversize"]  # Eq 9
        l_i = self._r_i - 0.5 * d_eff - p["ball_inner"]
        l_o = self._r_o - 0.5 * d_eff - p["ball_outer"]
        return (delta_r, delta_z, l_i, l_o), (c, s)

    # -- ball solves and loads (Eqs 11-22) ---------------------------------------------------
    def balls(self, t, q, waviness=True, steps="default", jacobian="exact", start="warm"):
        """Every ball's state: `(x_r, x_z, parts, converged, inputs, (cos psi, sin psi))`.

        `steps`: `"default"` (the instance's `newton_steps`), None (to convergence) or an int;
        `jacobian`: as [`bearingjax.internal.solve_balls`][]; `start`: `"warm"` (linear prediction
        about the operating point) or `"cold"` (`initial_guess`)."""
        inp, cs = self.ball_inputs(t, q, waviness)
        guess = None
        if start == "warm":
            dd = np.stack(inp) - self._d0
            g = self._x0 + np.einsum("bij,jb->ib", self._sens, dd)
            guess = (g[0], g[1])
        steps = self.newton_steps if steps == "default" else steps
        corr = self._corr if jacobian == "corrected" else None
        x_r, x_z, parts, ok = solve_balls(inp, self.c, guess, steps, jacobian, corr)
        parts = dict(parts, x_r=x_r, x_z=x_z)
        self.last_residual = float(
            np.max(np.abs(np.real(parts["r_r"])) + np.abs(np.real(parts["r_z"])))
            / np.min(self.c.force_scale)
        )
        return x_r, x_z, parts, ok, inp, cs

    def loads(self, t, q, waviness=True, **kw):
        """Loads `(bearings, 5)`, `(F_x, F_y, F_z, M_x, M_y)` on the rotor, and the flag
        that every ball converged (as `bearingjax.bearing_loads_at`)."""
        _, _, p, ok, _, (c, s) = self.balls(t, q, waviness, **kw)
        if not ok:
            self.unconverged_calls += 1

        # Moments r x F about the mass centre, r at the nominal groove centre of the rotor's
        # ring (Eq 22): inner (R_i, z_k + s dz0/2), outer (R_o, z_k - s dz0/2).
        def on_rotor(fr, fz, rad, ax):
            fx, fy, fzg = fr * c, fr * s, self._sign * fz
            return np.stack([fx, fy, fzg, rad * s * fzg - ax * fy, ax * fx - rad * c * fzg])

        d, sg = self._D, self._sign
        mg = p["mg"] / d
        ax_o = self._position - sg * 0.5 * self._dz0  # outer groove centre, axially
        if self.rotating == "inner":
            # The balls push the inner ring with -f_i (cos alpha_i, sin alpha_i) (local r, z).
            fr, fz = -p["f_i"] * p["cos_i"], -p["f_i"] * p["sin_i"]
            per_ball = on_rotor(fr, fz, self._R_i, self._position + sg * 0.5 * self._dz0)
            # Inner-race control: the friction lambda_i M_G / D on the ball, along
            # (sin alpha_i, -cos alpha_i), is returned to the inner ring at the inner contact
            # point, the ball centre less D/2 along the inner contact normal.
            t_f = 2.0 * self.c.inner_control * mg
            rad_c = self._R_o + p["x_r"] - 0.5 * d * p["cos_i"]
            ax_c = ax_o + sg * (p["x_z"] - 0.5 * d * p["sin_i"])
            per_ball = per_ball + on_rotor(-t_f * p["sin_i"], t_f * p["cos_i"], rad_c, ax_c)
        else:
            # The balls push the outer ring with f_o (cos alpha_o, sin alpha_o); under
            # outer-race control the friction lambda_o M_G / D on the ball, along
            # (-sin alpha_o, cos alpha_o), is returned at the outer contact point, the ball
            # centre plus D/2 along the outer contact normal.
            fr, fz = p["f_o"] * p["cos_o"], p["f_o"] * p["sin_o"]
            per_ball = on_rotor(fr, fz, self._R_o, ax_o)
            t_f = 2.0 * (1.0 - self.c.inner_control) * mg
            rad_c = self._R_o + p["x_r"] + 0.5 * d * p["cos_o"]
            ax_c = ax_o + sg * (p["x_z"] + 0.5 * d * p["sin_o"])
            per_ball = per_ball + on_rotor(t_f * p["sin_o"], -t_f * p["cos_o"], rad_c, ax_c)
        return np.add.reduceat(per_ball, self._starts, axis=1).T, ok

    def _stiffness(self):
        """`K = -d(sum of loads)/dq` at the centred rotor, t = 0, no waviness (complex step)."""
        k = np.zeros((5, 5))
        for j in range(5):
            dq = np.zeros(5, complex)
            dq[j] = 1j * _H
            lo, _ = self.loads(0.0, dq, waviness=False, steps=None, start="warm")
            k[:, j] = -lo.sum(axis=0).imag / _H
        return k

    def external_load(self, t):
        """External loads `(F_x, F_y, F_z, M_x, M_y)` on the rotor at time `t`."""
        out = self._constant.copy()
        for me, zs, phase in self._unbalance:
            a = me * self.speed**2
            f = a * np.array([np.cos(self.speed * t + phase), np.sin(self.speed * t + phase), 0.0])
            m_xyz = np.cross([0.0, 0.0, zs], f)
            out += np.array([f[0], f[1], 0.0, m_xyz[0], m_xyz[1]])
        return out

    def static_equilibrium(self, tol=1e-13, max_steps=50):
        """Rotor displacement `q` (m, rad) where the bearing loads at `t = 0` (balls solved to
        convergence) balance the constant external loads: Newton with a complex-step Jacobian,
        continued in the load (shares doubling from the preload's) where the load is more
        than the preload (balls unloaded at the equilibrium carry nothing)."""
        load = float(np.max(np.abs(self._constant)))
        shares = [1.0]
        while shares[0] * load > self.preload:
            shares.insert(0, shares[0] / 2.0)
        q = shares[0] * np.linalg.solve(self.stiffness, self._constant)
        scale = max(load, 1.0)
        for share in shares:
            for _ in range(max_steps):
                f = share * self._constant
                r = self.loads(0.0, q, waviness=False, steps=None)[0].sum(axis=0) + f
                jac = np.zeros((5, 5))
                for j in range(5):
                    dq = q.astype(complex)
                    dq[j] += 1j * _H
                    lo, _ = self.loads(0.0, dq, waviness=False, steps=None)
                    jac[:, j] = lo.sum(axis=0).imag / _H
                step = np.linalg.solve(jac, -r)
                q = q + step
                if np.max(np.abs(r)) < tol * scale:
                    break
            else:
                raise RuntimeError("numpy reference: the static equilibrium did not converge")
        return q

    # -- Eq 23 -----------------------------------------------------------------------------------
    def rhs(self, t, y):
        """Right-hand side of the scaled state `y = (q / s, q' / (s w0))` (as
        `bearingjax.vector_field(t, y, (model, wavinesses))`)."""
        sq, sv = Q_SCALE, Q_SCALE * W0
        y = np.asarray(y, float)
        q, v = y[:5] * sq, y[5:] * sv
        loads, _ = self.loads(t, q)
        force = loads.sum(axis=0) - self._gc @ v + self.external_load(t)
        acc = self._mass_inv @ force
        return np.concatenate([v / sq, acc / sv])


def _centred_inputs(g: Geometry, e):
    one = np.ones(1)
    return (one * (g.R_i - g.R_o), one * (g.A * np.sin(g.alpha0) + e), one * g.l_i, one * g.l_o)


def _ball_sensitivity(inp, c, x):
    """`dX / d(delta_r, delta_z, l_i, l_o)` (2x4) at a solution, by complex step."""
    out = np.zeros((2, 4))
    for j in range(4):
        pert = [v.astype(complex) for v in inp]
        pert[j] = pert[j] + 1j * _H * c.A
        x_r, x_z, _, _ = solve_balls(pert, c, guess=(x[0] + 0j, x[1] + 0j))
        out[:, j] = [x_r.imag[0] / (_H * c.A[0]), x_z.imag[0] / (_H * c.A[0])]
    return out


def preload_offset(g: Geometry, load, speed, centrifugal=True, gyroscopic=True, rotating="inner"):
    """Axial compression `e` (m) that makes the centred bearing carry `load` (N):
    `Z (f_i sin(alpha_i) - lambda_i M_G cos(alpha_i) / D) = P` by Brent's method over the
    converged ball equilibrium."""
    from scipy.optimize import brentq

    wi, wo = (speed, 0.0) if rotating == "inner" else (0.0, speed)
    c1 = BallConstants([g], [1], wi, wo, centrifugal, gyroscopic)

    def excess(e):
        _, _, p, ok = solve_balls(_centred_inputs(g, e), c1)
        if not ok:
            raise RuntimeError(f"numpy reference: ball solve failed at offset {e:.3g} m")
        # The inner ring's axial balance, Eq 21's F_z: f_i sin(alpha_i) - lambda_i M_G / D cos.
        lam_i = 2.0 * g.inner_control
        axial = p["f_i"][0] * p["sin_i"][0] - lam_i * p["mg"][0] / g.D * p["cos_i"][0]
        return g.n * float(axial) / load - 1.0

    q_ball = load / (g.n * np.sin(g.alpha0))
    e0 = 2.0 * (q_ball / g.K_i) ** (2.0 / 3.0) / np.sin(g.alpha0)
    # The centrifugal force wedges the balls between the races, so at speed the root may lie
    # at a small or even negative compression: expand the bracket both ways.
    lo, hi, step = 0.5 * e0, 2.0 * e0, e0
    for _ in range(60):
        if excess(lo) <= 0:
            break
        lo, step = lo - step, 2.0 * step
    for _ in range(60):
        if excess(hi) >= 0:
            break
        hi *= 2.0
    return float(brentq(excess, lo, hi, xtol=1e-22, rtol=4 * np.finfo(float).eps, maxiter=200))

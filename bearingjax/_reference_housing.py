"""The numpy reference with housing bodies (`Spindle.housings`): an independent
implementation of `bearingjax._housing`'s equations beside `bearingjax._reference`'s, for the
tests.

Each housed bearing's outer ring translates by `u_k = (x, y, z)`; its balls see the rotor's
rigid motion less `u_k` (the groove centres of the outer ring move with it, the housing does
not tilt), and the ring feels the balls' outer contact forces, `f_o (cos alpha_o cos psi,
cos alpha_o sin psi, s_k sin alpha_o)`, with the outer-race control friction `2 M_G / D` along
the local `(sin alpha_o, -cos alpha_o)`. Its motion is measured from the static position where
its springs carry that force at the operating point (the centred rotor, or the static
displacement under point loads, at `t = 0`, no waviness).
"""

import numpy as np

from ._reference import Q_SCALE, W0, ReferenceRotor, _f


class HousedReferenceRotor(ReferenceRotor):
    """[`ReferenceRotor`][bearingjax.internal.ReferenceRotor] with the spindle's housings:
    state `y = (q, u, q', u') / (s, s, s w0, s w0)`, `u` each housed bearing's `(x, y, z)`.

    Attributes beyond the reference's: `housed` (bearing indices), `housing_preload`
    (`(h, 3)`, N)."""

    def __init__(self, spindle, wavinesses=None, **kw):
        self._u_balls = None
        super().__init__(spindle, wavinesses, **kw)
        self.housed = [k for k, h in enumerate(spindle.housings) if h is not None]
        hs = [spindle.housings[k] for k in self.housed]
        self._hmass = np.array([_f(h.mass) for h in hs])
        self._hk = np.array([[_f(h.radial_stiffness)] * 2 + [_f(h.axial_stiffness)] for h in hs])
        self._hc = np.array([[_f(h.radial_damping)] * 2 + [_f(h.axial_damping)] for h in hs])
        q0 = self.static_equilibrium() if np.any(self._constant != 0) else np.zeros(5)
        self.housing_preload = self.housing_forces(0.0, q0, np.zeros((len(hs), 3)), False)[1]

    def ball_inputs(self, t, q, waviness=True):
        """As the reference's, with each ball's rotor motion taken relative to its housing."""
        if self._u_balls is None:
            return super().ball_inputs(t, q, waviness)
        x, y, z, tx, ty = q
        u = self._u_balls
        return super().ball_inputs(t, (x - u[0], y - u[1], z - u[2], tx, ty), waviness)

    def housing_forces(self, t, q, u, waviness=True):
        """`(loads on the rotor (bearings, 5), forces of the balls on each housed outer ring
        (h, 3))` with the rotor at `q` and the housings displaced by `u` `(h, 3)`."""
        per_bearing = np.zeros((self.nb, 3))
        per_bearing[self.housed] = u
        self._u_balls = per_bearing[self._bearing].T  # (3, balls)
        try:
            loads, _ = self.loads(t, q, waviness)
            _, _, p, _, _, (c, s) = self.balls(t, q, waviness)
        finally:
            self._u_balls = None
        sg = self._sign
        t_f = 2.0 * (1.0 - self.c.inner_control) * p["mg"] / self._D
        fr = p["f_o"] * p["cos_o"] + t_f * p["sin_o"]
        fz = p["f_o"] * p["sin_o"] - t_f * p["cos_o"]
        per_ball = np.stack([fr * c, fr * s, sg * fz])
        on_rings = np.add.reduceat(per_ball, self._starts, axis=1).T
        return loads, on_rings[self.housed]

    def rhs(self, t, y):
        """Right-hand side of the scaled state (as `bearingjax.vector_field`)."""
        h = len(self.housed)
        n = 5 + 3 * h
        y = np.asarray(y, float)
        q, u = y[:5] * Q_SCALE, (y[5:n] * Q_SCALE).reshape(h, 3)
        v, w = y[n : n + 5] * Q_SCALE * W0, (y[n + 5 :] * Q_SCALE * W0).reshape(h, 3)
        loads, fh = self.housing_forces(t, q, u)
        acc = self._mass_inv @ (loads.sum(axis=0) - self._gc @ v + self.external_load(t))
        acc_h = (fh - self.housing_preload - self._hk * u - self._hc * w) / self._hmass[:, None]
        s, sv = Q_SCALE, Q_SCALE * W0
        return np.concatenate([v / s, w.ravel() / s, acc / sv, acc_h.ravel() / sv])

"""Linearised bearing coefficients over speed: the 5x5 stiffness (and damping) of each bearing at
its preloaded operating point, about the bearing's own centre, on a speed grid.

[`bearingjax.bearing_stiffness`][] gives `K_k = -d(load of bearing k on the rotor)/dq` with
`q = (x, y, z, theta_x, theta_y)` of the rotor's mass centre. Rotor codes (ROSS, finite
elements) put a bearing at a node, with the displacement *of that node*: at axial position
`z_k` a small rotation moves the point by `theta x r`, so `q_k = T q` with
`x_k = x + z_k theta_y`, `y_k = y - z_k theta_x` and `K_c = T^T K_k T`; this module
returns `K_k = T^-T K_c T^-1`, the stiffness about the bearing centre (its translational
block is what a rotor code calls `kxx, kxy, kyx, kyy, kzz`; its rows 3-4 are the bearing's own
tilt stiffness, which depends on the contact angles and the pitch radius).

Damping. The model's only damping is the paper's numerical damping `c diag(K)` on the
translations ([`bearingjax.prepare`][]); [`bearingjax.bearing_coefficients`][] reports that
(`numerical_damping=0` for none), per bearing.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._rotor import Spindle, bearing_stiffness


def transfer(position: float) -> np.ndarray:
    """`T` with `q_bearing = T q_centre` for a bearing at axial `position` (m)."""
    t = np.eye(5)
    t[0, 4] = position
    t[1, 3] = -position
    return t


def to_centre(stiffness_local, position: float) -> np.ndarray:
    """`T^T K T`: a stiffness about the bearing centre back to the rotor's mass centre."""
    t = transfer(position)
    return t.T @ np.asarray(stiffness_local, float) @ t


@dataclass(frozen=True)
class BearingCoefficients:
    """Linearised coefficients of one bearing over speed, about the bearing centre (SI).

    - `speeds_rpm` `(n,)`; `speeds` `(n,)` in rad/s (what ROSS calls `frequency`).
    - `stiffness`, `damping`: `(n, 5, 5)` over `(x, y, z, theta_x, theta_y)` (N/m, N/rad,
      N m/m, N m/rad; N s/m ...).
    - `position` (m, from the mass centre), `index` (the bearing in the spindle).
    - Properties `kxx, kyy, kxy, kyx, kzz, cxx, cyy, cxy, cyx, czz` `(n,)`.
    """

    speeds_rpm: np.ndarray
    stiffness: np.ndarray
    damping: np.ndarray
    position: float
    index: int

    @property
    def speeds(self) -> np.ndarray:
        return np.asarray(self.speeds_rpm) * 2.0 * np.pi / 60.0

    def _k(self, i, j):
        return self.stiffness[:, i, j]

    def _c(self, i, j):
        return self.damping[:, i, j]

    kxx = property(lambda s: s._k(0, 0))
    kyy = property(lambda s: s._k(1, 1))
    kxy = property(lambda s: s._k(0, 1))
    kyx = property(lambda s: s._k(1, 0))
    kzz = property(lambda s: s._k(2, 2))
    cxx = property(lambda s: s._c(0, 0))
    cyy = property(lambda s: s._c(1, 1))
    cxy = property(lambda s: s._c(0, 1))
    cyx = property(lambda s: s._c(1, 0))
    czz = property(lambda s: s._c(2, 2))

    def at_centre(self) -> np.ndarray:
        """The stiffness about the rotor's mass centre, `(n, 5, 5)` (what the spindle sees)."""
        return np.stack([to_centre(k, self.position) for k in self.stiffness])

    def as_dict(self) -> dict:
        """Plain lists for JSON."""
        d = {
            "index": self.index,
            "position_m": self.position,
            "speeds_rpm": np.asarray(self.speeds_rpm).tolist(),
            "stiffness_5x5": self.stiffness.tolist(),
            "damping_5x5": self.damping.tolist(),
            "dofs": ["x", "y", "z", "theta_x", "theta_y"],
        }
        for k in ("kxx", "kyy", "kxy", "kyx", "kzz", "cxx", "cyy", "cxy", "cyx", "czz"):
            d[k] = getattr(self, k).tolist()
        return d


def bearing_coefficients(spindle: Spindle, speeds_rpm, numerical_damping: float = 1e-5) -> tuple:
    """Linearised coefficients of every bearing of `spindle` over `speeds_rpm`.

    At every speed the operating point is solved again (preload offsets, contact angles,
    centrifugal force and gyroscopic moment of the balls) and the stiffness is the exact
    derivative (forward-mode AD through the implicit ball equilibrium). One compiled program
    serves the whole grid (the speed is a traced leaf).

    **Arguments:** `speeds_rpm` (rev/min, >= 0); `numerical_damping` `c` (s) of the model's
    damping `c diag(K)` on the translations (as [`bearingjax.prepare`][]; 0 for none).

    **Returns:** tuple of [`bearingjax.BearingCoefficients`][], one per bearing.

    **Raises:** `ValueError` for negative or non-finite speeds; the stiffness's own errors.
    """
    speeds = np.atleast_1d(np.asarray(speeds_rpm, float))
    if (
        speeds.ndim != 1
        or speeds.size == 0
        or not np.all(np.isfinite(speeds))
        or np.any(speeds < 0)
    ):
        raise ValueError(
            f"speeds_rpm must be a non-empty 1-D grid of finite speeds >= 0, got {speeds_rpm!r}"
        )
    if not np.isfinite(numerical_damping) or numerical_damping < 0:
        raise ValueError(f"numerical_damping = {numerical_damping} must be >= 0 (s)")
    nb = len(spindle.bearings)
    pos = [float(np.asarray(p)) for p in spindle.positions]
    ks = np.zeros((nb, speeds.size, 5, 5))
    for i, n in enumerate(speeds):
        kc = np.asarray(bearing_stiffness(spindle.with_speed_rpm(float(n))))
        if not np.all(np.isfinite(kc)):
            from ._results import SolverError

            raise SolverError(
                f"bearing_coefficients: stiffness not finite at {n:.6g} rpm (the "
                "operating point did not converge)",
                None,
            )
        for k in range(nb):
            ti = np.linalg.inv(transfer(pos[k]))
            ks[k, i] = ti.T @ kc[k] @ ti
    out = []
    for k in range(nb):
        c = np.zeros_like(ks[k])
        for j in range(3):
            c[:, j, j] = numerical_damping * ks[k][:, j, j]
        out.append(BearingCoefficients(speeds, ks[k], c, pos[k], k))
    return tuple(out)

"""Random waviness: distributions of bearing imperfections for Monte Carlo studies.

A [`bearingjax.WavinessDistribution`][] describes one bearing: for each component (inner/outer race,
radial and axial; balls) a set of orders (static) with an [`bearingjax.OrderLaw`][] giving the law
of each order's amplitude, plus a normal ball oversize. Phases are uniform in `[0, 2 pi)`.
Balls are independent of one another (waviness and oversize).

Sampling is pure and reparameterised: a key fixes the uniform/normal draws, and amplitudes are
smooth functions of the law parameters (`fixed`: `a`; `uniform` up to a tolerance `t`:
`t u`; `rayleigh` with RMS `r`: `r sqrt(-log u)`; `lognormal` with median `m` and
log-spread `s`: `m exp(s n)`), so `jax.grad` with respect to the parameters at fixed
keys is the pathwise derivative. Sample `i` of a study with seed `s` is drawn from
`jax.random.fold_in(jax.random.key(s), i)` ([`bearingjax.sample_key`][]), whatever the chunking.
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._checks import as_float_array, concrete_array
from .._custom_types import Array
from .._waviness import COMPONENTS as WAVINESS_COMPONENTS
from .._waviness import (
    LINE_FAMILY,
    RACE_COMPONENTS,
    BallWaviness,
    RaceWaviness,
    Waviness,
    _check_orders,
)

LAWS = ("fixed", "uniform", "rayleigh", "lognormal")
# The sampled components: the waviness components and the balls' oversize.
COMPONENTS = WAVINESS_COMPONENTS + ("oversize",)


class OrderLaw(eqx.Module):
    """Amplitude laws of a set of waviness orders.

    **Fields:**

    - `orders`: static tuple of distinct integers >= 1 (any number, e.g. 100).
    - `laws`: static tuple, one of `"fixed"`, `"uniform"`, `"rayleigh"`, `"lognormal"`
      per order (a single string is repeated).
    - `scale` (m, one per order): the fixed amplitude, the uniform tolerance (upper bound), the
      Rayleigh RMS (`sqrt(E[A^2])`) or the lognormal median.
    - `spread` (one per order): the lognormal standard deviation of `log A` (ignored by the
      other laws; default 0.5).
    """

    orders: tuple = eqx.field(static=True)
    laws: tuple = eqx.field(static=True)
    scale: Array = eqx.field(converter=as_float_array)
    spread: Array = eqx.field(converter=as_float_array)

    def __init__(self, orders, laws="rayleigh", scale=0.0, spread=0.5):
        orders = tuple(int(o) for o in orders) if not isinstance(orders, tuple) else orders
        _check_orders(orders, "OrderLaw")
        n = len(orders)
        laws = (laws,) * n if isinstance(laws, str) else tuple(laws)
        if len(laws) != n or any(law not in LAWS for law in laws):
            raise ValueError(f"laws must be one of {LAWS} (or one per order, {n}), got {laws!r}")
        self.orders, self.laws = orders, laws
        self.scale = jnp.broadcast_to(jnp.asarray(scale, float), (n,))
        self.spread = jnp.broadcast_to(jnp.asarray(spread, float), (n,))
        s, sp = concrete_array(self.scale), concrete_array(self.spread)
        if s is not None and (not np.all(np.isfinite(s)) or np.any(s < 0)):
            raise ValueError(f"OrderLaw scale (m) must be finite and >= 0, got {s}")
        if sp is not None and (not np.all(np.isfinite(sp)) or np.any(sp < 0)):
            raise ValueError(f"OrderLaw spread must be finite and >= 0, got {sp}")

    @classmethod
    def power_law(
        cls, orders, exponent: float, total_rms: float, law: str = "rayleigh", spread: float = 0.5
    ) -> "OrderLaw":
        """Orders with mean-square amplitude `E[A_l^2] ~ l^(-2 exponent)` (amplitude `~
        l^-p`), scaled so that the profile's expected total RMS `sqrt(sum_l E[A_l^2] / 2)`
        is `total_rms` (m). With `law="rayleigh"` the scale is the per-order RMS; for the
        other laws the scale is set to give the same `E[A_l^2]` (uniform: `t^2/3`,
        fixed: `a^2`, lognormal: `m^2 exp(2 s^2)`)."""
        orders = tuple(int(o) for o in orders)
        lv = np.asarray(orders, float)
        ms = lv ** (-2.0 * float(exponent))
        ms = ms * (2.0 * float(total_rms) ** 2 / np.sum(ms))  # E[A_l^2]
        factor = {
            "rayleigh": 1.0,
            "fixed": 1.0,
            "uniform": 3.0,
            "lognormal": float(np.exp(-2 * spread**2)),
        }
        if law not in factor:
            raise ValueError(f"law must be one of {LAWS}, got {law!r}")
        return cls(orders, law, np.sqrt(ms * factor[law]), spread)

    def mean_square(self) -> Array:
        """`E[A^2]` per order (m^2)."""
        out = []
        for i, law in enumerate(self.laws):
            s, sp = self.scale[i], self.spread[i]
            out.append(
                {
                    "fixed": s**2,
                    "uniform": s**2 / 3,
                    "rayleigh": s**2,
                    "lognormal": s**2 * jnp.exp(2 * sp**2),
                }[law]
            )
        return jnp.stack(out) if out else jnp.zeros(0)

    def sample_amplitudes(self, key, shape=()) -> Array:
        """Amplitudes (m) of shape `shape + (len(orders),)`, >= 0."""
        n = len(self.orders)
        ku, kn = jax.random.split(key)
        u = 1.0 - jax.random.uniform(ku, shape + (n,), dtype=float)  # (0, 1]
        z = jax.random.normal(kn, shape + (n,), dtype=float)
        out = jnp.zeros(shape + (n,))
        for law in set(self.laws):
            mask = np.array([lw == law for lw in self.laws])
            if law == "fixed":
                val = jnp.broadcast_to(self.scale, shape + (n,))
            elif law == "uniform":
                val = self.scale * (1.0 - u)
            elif law == "rayleigh":
                val = self.scale * jnp.sqrt(-jnp.log(u))  # RMS r: r sqrt(E[-log U]) = r
            else:
                val = self.scale * jnp.exp(self.spread * z)
            out = jnp.where(jnp.asarray(mask), val, out)
        return out


def _none_or(t, what):
    if t is not None and not isinstance(t, OrderLaw):
        raise TypeError(f"{what} must be an OrderLaw or None, got {type(t).__name__}")
    return t


class WavinessDistribution(eqx.Module):
    """The random imperfections of one bearing with `n_balls` balls.

    **Fields:** `inner_radial`, `outer_radial`, `inner_axial`, `outer_axial` (race waviness),
    `balls` (each ball's waviness, independent per ball): [`bearingjax.OrderLaw`][] or None;
    `oversize_std` (m): standard deviation of each ball's oversize (normal, zero mean; 0 for
    none).
    """

    n_balls: int = eqx.field(static=True)
    inner_radial: OrderLaw | None
    outer_radial: OrderLaw | None
    inner_axial: OrderLaw | None
    outer_axial: OrderLaw | None
    balls: OrderLaw | None
    oversize_std: Array

    def __init__(
        self,
        n_balls,
        inner_radial=None,
        outer_radial=None,
        inner_axial=None,
        outer_axial=None,
        balls=None,
        oversize_std=0.0,
    ):
        if isinstance(n_balls, bool) or not isinstance(n_balls, (int, np.integer)) or n_balls < 3:
            raise ValueError(f"n_balls = {n_balls!r} must be an integer >= 3")
        self.n_balls = int(n_balls)
        self.inner_radial = _none_or(inner_radial, "inner_radial")
        self.outer_radial = _none_or(outer_radial, "outer_radial")
        self.inner_axial = _none_or(inner_axial, "inner_axial")
        self.outer_axial = _none_or(outer_axial, "outer_axial")
        self.balls = _none_or(balls, "balls")
        self.oversize_std = jnp.asarray(oversize_std, float)
        o = concrete_array(self.oversize_std)
        if self.oversize_std.shape != ():
            raise ValueError(
                f"oversize_std must be a scalar (m), got shape {self.oversize_std.shape}"
            )
        if o is not None and (not np.isfinite(o) or o < 0):
            raise ValueError(f"oversize_std = {o} m must be finite and >= 0")

    def sample(self, key) -> Waviness:
        """One [`bearingjax.Waviness`][] drawn with `key` (pure, vmappable,
        differentiable in the law parameters)."""
        kw = {}
        for c, name in enumerate(RACE_COMPONENTS):
            law = getattr(self, name)
            if law is None:
                continue
            ka, kp = jax.random.split(jax.random.fold_in(key, c))
            kw[name] = RaceWaviness(
                law.orders,
                law.sample_amplitudes(ka),
                jax.random.uniform(kp, (len(law.orders),), float, 0.0, 2 * jnp.pi),
            )
        if self.balls is not None:
            ka, kp = jax.random.split(jax.random.fold_in(key, 4))
            shape = (self.n_balls,)
            kw["balls"] = BallWaviness(
                self.balls.orders,
                self.balls.sample_amplitudes(ka, shape),
                jax.random.uniform(kp, shape + (len(self.balls.orders),), float, 0.0, 2 * jnp.pi),
            )
        z = jax.random.normal(jax.random.fold_in(key, 5), (self.n_balls,), dtype=float)
        kw["oversize"] = self.oversize_std * z
        return Waviness(self.n_balls, **kw)

    def components(self) -> list:
        """`(line component, order)` pairs this distribution can excite (for Table 3)."""
        out = []
        for name in WAVINESS_COMPONENTS:
            law, fam = getattr(self, name), LINE_FAMILY[name]
            if law is not None:
                out += [(fam, o) for o in law.orders if (fam, o) not in out]
        if concrete_array(self.oversize_std) is None or float(self.oversize_std) > 0:
            out.append(("oversize", 1))
        return out


def sample_key(seed, index) -> Array:
    """The key of sample `index` of a study with `seed`: `fold_in(key(seed), index)`.

    The one home of the seed-to-key rule: [`bearingjax.monte_carlo`][] draws every sample's
    key here (with `seed` and `index` as traced `uint32` arrays inside its compiled blocks,
    which give the same keys as Python integers). `seed` an integer in `[0, 2^32)`."""
    s = concrete_array(seed)
    if s is not None and not (s.ndim == 0 and s == np.floor(s) and 0 <= s < 2**32):
        raise ValueError(f"seed = {seed!r} must be an integer in [0, 2^32)")
    if isinstance(seed, (int, np.integer)):
        seed = int(seed)
    return jax.random.fold_in(jax.random.key(seed), index)


def sample_waviness(distribution, key):
    """Draw from a [`bearingjax.WavinessDistribution`][] (a [`bearingjax.Waviness`][]) or from a
    tuple of them, one per bearing (None for a perfect bearing), giving a tuple; bearing `k` uses
    `fold_in(key, k)`."""
    if isinstance(distribution, WavinessDistribution):
        return distribution.sample(key)
    if not isinstance(distribution, (tuple, list)):
        raise TypeError(
            "distribution must be a WavinessDistribution or a tuple of them (or None "
            f"per bearing), got {type(distribution).__name__}"
        )
    return tuple(
        None if d is None else d.sample(jax.random.fold_in(key, k))
        for k, d in enumerate(distribution)
    )


def parameter_names(distribution) -> list:
    """Names of the differentiable parameters, in the order of `jax.tree_util.tree_leaves`
    of `eqx.filter(distribution, eqx.is_inexact_array)` flattened element by element, e.g.
    `"b0.inner_radial.scale[l=16]"`."""
    dists = distribution if isinstance(distribution, (tuple, list)) else (distribution,)
    names = []
    for k, d in enumerate(dists):
        if d is None:
            continue
        pre = f"b{k}." if isinstance(distribution, (tuple, list)) else ""
        for name in WAVINESS_COMPONENTS:
            law = getattr(d, name)
            if law is None:
                continue
            names += [f"{pre}{name}.scale[l={o}]" for o in law.orders]
            names += [f"{pre}{name}.spread[l={o}]" for o in law.orders]
        names.append(f"{pre}oversize_std")
    return names


def flat_parameters(tree) -> np.ndarray:
    """The differentiable leaves of a distribution (or of its gradient) as one flat vector, in
    the order of [`bearingjax.internal.parameter_names`][]."""
    leaves = jax.tree_util.tree_leaves(eqx.filter(tree, eqx.is_inexact_array))
    return np.concatenate([np.ravel(np.asarray(x)) for x in leaves]) if leaves else np.zeros(0)

"""Shared test helpers."""


def central_difference(f, x, h):
    """Central finite difference of scalar `f` at scalar `x` with step `h`."""
    return (float(f(x + h)) - float(f(x - h))) / (2.0 * h)


def assert_rel(a, b, tol, what=""):
    a, b = float(a), float(b)
    rel = abs(a - b) / max(abs(b), 1e-300)
    assert rel <= tol, f"{what}: {a!r} vs {b!r}, relative difference {rel:.3g} > {tol:.3g}"

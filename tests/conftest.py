import jax
import pytest

import bearingjax  # noqa: F401  (enables float64)

jax.config.update("jax_numpy_dtype_promotion", "strict")


@pytest.fixture(scope="session")
def paper_bearing():
    return bearingjax.presets.jang_jeong_2004_bearing()


@pytest.fixture(scope="session")
def paper_spindle():
    return bearingjax.presets.jang_jeong_2004()


@pytest.fixture(autouse=True, scope="module")
def _free_compiled_programs():
    """Drop compiled programs after each test file: a long session otherwise holds every
    executable it ever compiled (several GB)."""
    yield
    jax.clear_caches()

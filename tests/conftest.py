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

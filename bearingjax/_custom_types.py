"""Type aliases. Shapes are written in annotations; units in SI unless the name says."""

from jaxtyping import Array, ArrayLike, Bool, Float, Int

Scalar = Float[Array, ""]
ScalarLike = float | Float[ArrayLike, ""]
BallArray = Float[Array, " balls"]

__all__ = ["Array", "ArrayLike", "Bool", "Float", "Int", "Scalar", "ScalarLike", "BallArray"]

"""An example Python reference for ``reference.kind = "python"`` (studies/ellipse.toml).

Any JAX-traceable function ``t -> (x, y)`` [m] (t in seconds) works; a tuple return is
accepted (it is stacked into shape (2,)).  This one is the ellipse ``x = 2 cos(t/4)``,
``y = sin(t/4)``: the Lissajous reference with ``wx = wy = 0.25``, ``px = pi/2``.
"""

import jax.numpy as jnp


def ellipse(t):
    return 2.0 * jnp.cos(0.25 * t), 1.0 * jnp.sin(0.25 * t)

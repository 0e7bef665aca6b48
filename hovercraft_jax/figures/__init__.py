"""Figures: matplotlib only (the backend is the caller's; the CLI calls ``common.use_agg()``).
Data in (NumPy arrays, floats, built-in containers), PNG out; they never simulate and import
nothing of the package but ``hovercraft_jax.util``."""

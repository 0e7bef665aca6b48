"""Figures: matplotlib only (Agg).  Data in (NumPy arrays, floats, built-in containers), PNG
out; they never simulate and import nothing of the package but ``hovercraft_jax.util``."""

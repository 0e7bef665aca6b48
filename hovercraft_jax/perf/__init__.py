"""Measurement tooling: how fast the engine runs and why, apart from the science.

``bench`` (the throughput of the Monte Carlo engine in float32 and float64 against the NumPy
oracle and the Numba loop: vehicle-control-steps per second, CPU time per step, compile time,
peak memory, each configuration in a child process of its own), ``numba_loop`` (the benchmark's
compiled baseline: the same closed loop and streaming metrics as a scalar Numba loop),
``hlo_cost`` (what a compiled XLA program costs: FLOPs, transcendentals and bytes with every
while loop at its trip count, and an op count of the optimised HLO), ``roofline`` (per-step
counts of the benchmark's compiled chunk, this machine's FMA, ``sin`` and memory peaks, the
fraction of each the engine reaches) and ``report`` (a benchmark report as Markdown, and its run
folder).  Only :mod:`hovercraft_jax.cli` imports this package; it is the one place that imports
JAX's private modules (``jaxlib._hlo``, ``jaxlib._jax``, for the cost analysis of an HLO text)
and Numba.  Nothing is imported here: each module loads what it measures with.
"""

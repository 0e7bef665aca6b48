"""Property-based tests (hypothesis) of the plant, the controller and the batched simulator.

Every hypothesis example is one *batch* of drawn cases simulated at once (vmap), with
fixed batch sizes and sample counts per test so that the jitted simulator compiles
once per test.  A failing property ``note``s the failing case as a pasteable repr
(the dataclasses of :mod:`tests.properties.strategies` and of ``hovercraft_jax``).
"""

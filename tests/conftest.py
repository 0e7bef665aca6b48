"""Test configuration: float64 strict dtype promotion and rank promotion that raises, for every test (as
diffrax/equinox do), and the hypothesis profiles (``ci`` default, ``thorough``)."""

import os
import sys

import pytest

try:
    import jax
except ModuleNotFoundError as exc:  # the tests run in a Python without the project installed
    raise pytest.UsageError(
        f"{exc.name} is not installed for {sys.executable}: install the project into this Python first "
        '(`python -m pip install -e ".[test]" && python -m pytest -q`, as README.md says), or run the tests '
        "with the Python of the environment it is installed in"
    ) from None

jax.config.update("jax_enable_x64", True)
jax.config.update("jax_numpy_dtype_promotion", "strict")
jax.config.update("jax_numpy_rank_promotion", "raise")

from hypothesis import HealthCheck, settings  # noqa: E402

settings.register_profile(
    "ci",
    max_examples=25,
    deadline=None,
    derandomize=True,
    print_blob=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
settings.register_profile(
    "thorough",
    max_examples=500,
    deadline=None,
    print_blob=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))

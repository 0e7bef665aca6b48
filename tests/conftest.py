"""Test configuration: float64 strict dtype promotion and rank promotion that raises, for every test (as
diffrax/equinox do), the hypothesis profiles (``ci`` default, ``thorough``), and one JAX compilation
cache per test session.

The cache (JAX's persistent compilation cache in a fresh temporary folder, removed at the end) is
shared by this process and every command-line subprocess a test starts (they inherit the environment):
a program compiled once in the session is not compiled again by the next process that needs it.  It
starts empty, so every program is still compiled once per session; what it saves are the repeats.
"""

import atexit
import os
import shutil
import sys
import tempfile

import pytest

_CACHE = tempfile.mkdtemp(prefix="hovercraft-jax-test-cache-")
atexit.register(shutil.rmtree, _CACHE, ignore_errors=True)
os.environ["JAX_COMPILATION_CACHE_DIR"] = _CACHE
os.environ["JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS"] = "0.2"
os.environ["JAX_PERSISTENT_CACHE_MIN_ENTRY_SIZE_BYTES"] = "-1"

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

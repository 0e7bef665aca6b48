"""Test configuration: float64 strict dtype promotion and rank promotion that raises, for every test (as
diffrax/equinox do), the hypothesis profiles (``ci`` default, ``thorough``), and one persistent JAX
compilation cache (:data:`COMPILATION_CACHE`) shared by the test process and every command it runs in a
subprocess: a program compiled once is loaded, not compiled again (the cache holds compiled programs,
keyed by their HLO, options and versions, never results)."""

import os
import sys
from pathlib import Path

import pytest

try:
    import jax
except ModuleNotFoundError as exc:  # the tests run in a Python without the project installed
    raise pytest.UsageError(
        f"{exc.name} is not installed for {sys.executable}: install the project into this Python first "
        '(`python -m pip install -e ".[test]" && python -m pytest -q`, as README.md says), or run the tests '
        "with the Python of the environment it is installed in"
    ) from None

#: under pytest's cache folder: a fresh clone starts empty, an edit loop reuses what it compiled
COMPILATION_CACHE = Path(__file__).resolve().parents[1] / ".pytest_cache" / "jax-compilation-cache"
os.environ.setdefault("JAX_COMPILATION_CACHE_DIR", str(COMPILATION_CACHE))  # inherited by subprocesses
# every program, however quick to compile: a fresh process (the subprocess tests, the journey) then
# loads what another compiled, the small op-by-op programs included, instead of compiling it anew
os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0")
jax.config.update("jax_compilation_cache_dir", os.environ["JAX_COMPILATION_CACHE_DIR"])
jax.config.update(
    "jax_persistent_cache_min_compile_time_secs", float(os.environ["JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS"])
)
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

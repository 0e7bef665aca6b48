"""The worst-case search of a study that pins its disturbance (``disturbance.vector``) searches
about the pinned vector: with no admissible freedom (level 0) the searched disturbance is the
vector itself at every sample."""

import jax.numpy as jnp
import numpy as np
import pytest

from hovercraft_jax.analyses.worstcase.problem import make_worstcase_problem, trace_of
from hovercraft_jax.core.disturbances import parametric_disturbance
from hovercraft_jax.study import build_cell, parse_study

VECTOR = [0.03, -0.02, 0.1]


def _problem(tmp_path, vector):
    scenario = {"disturbance.level": 0.0, "run.substeps": 1} | ({"disturbance.vector": vector} if vector else {})
    study = parse_study({"study": {"vehicles": 2, "duration": 1.0, "transient": 0.5}, "scenario": scenario}, "s.toml")
    return make_worstcase_problem(build_cell(study.cells()[0], study.settings), seed=1, cell_index=0)


def _zero_search(level):
    z = jnp.zeros((1, 3, 1))
    return parametric_disturbance(
        jnp.asarray(level)[None], pieces=z, value=z[..., 0], amp=z, freq=z, phase=z, hold=jnp.ones(1)
    )


@pytest.mark.slow
def test_the_search_sees_the_pinned_vector(tmp_path):
    pinned = _problem(tmp_path, VECTOR)
    a = trace_of(pinned, _zero_search(pinned.level))
    np.testing.assert_allclose(a.delta, np.broadcast_to(VECTOR, a.delta.shape), rtol=0, atol=1e-15)
    assert _problem(tmp_path, None).cell.draws.dist_offset is None  # without the key nothing is pinned

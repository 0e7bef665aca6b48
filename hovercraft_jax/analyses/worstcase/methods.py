"""The worst-case search's methods: their names and the gradient method's settings (read by
the ``[worstcase]`` options and by the comparison that runs them)."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["METHODS", "VECTOR_METHODS", "GradientSettings"]

#: the compared methods, in report order
METHODS = ("random", "cem", "grad_cem", "rollout")
#: the methods that search a parametrised space (a search vector z); ``rollout`` plays per sample
VECTOR_METHODS = ("random", "cem", "grad_cem")


@dataclass(frozen=True)
class GradientSettings:
    """Projected gradient ascent on the surrogate: ``starts`` random starting vectors, ``steps``
    Adam steps of rate ``lr`` (in units of z), the width annealed geometrically from
    ``width0`` to ``width_min`` over the steps, log-sum-exp temperature ``temperature`` [m];
    then the CEM on the true loop from the best iterate with std ``refine_sigma0``."""

    starts: int = 2
    steps: int = 6
    lr: float = 0.25
    width0: float = 0.5
    width_min: float = 0.1
    temperature: float = 0.005
    refine_sigma0: float = 0.3

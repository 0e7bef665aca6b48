"""Key derivation: every random draw comes from ``jax.random.key(seed)`` through
``fold_in`` with the cell index, the vehicle index and a fixed stream tag, so a
vehicle's draws never depend on batch size, chunking or device count.  The ``fold_in`` is
``jax.random.fold_in`` bit for bit, with the hash written out (:mod:`hovercraft_jax.core.threefry`:
on the CPU ``jax.random``'s is a rolled loop, a kernel of its own to compile)."""

from __future__ import annotations

from typing import Any

import jax

from . import threefry

__all__ = ["STREAMS", "ANALYSES", "vehicle_key", "stream", "analysis_key"]

#: Fixed tags of the independent random streams of one vehicle.
STREAMS = {"noise": 0, "disturbance": 1, "init": 2, "gains": 3, "vehicle": 4, "fans": 5}
#: Tags of analyses that draw their own randomness per cell (beyond any cell index, so an
#: analysis key never equals a vehicle key)
ANALYSES = {"tail": 0xFFFF0001}


def vehicle_key(seed: int, cell: Any, vehicle: Any) -> jax.Array:
    """Key of vehicle ``vehicle`` of cell ``cell`` of a study seeded with ``seed``.

    The same (seed, cell, vehicle) gives the same key in any batch, chunk or process:

    ```pycon
    >>> import jax
    >>> from hovercraft_jax.core.keys import vehicle_key
    >>> jax.random.key_data(vehicle_key(2013, 0, 5)).tolist()
    [4110885121, 2630135713]

    ```
    """
    return threefry.fold_in(threefry.fold_in(jax.random.key(seed), cell), vehicle)


def stream(key: jax.Array, name: str) -> jax.Array:
    """Independent sub-key ``name`` (one of :data:`STREAMS`) of a vehicle key."""
    return threefry.fold_in(key, STREAMS[name])


def analysis_key(seed: int, name: str, cell: Any) -> jax.Array:
    """Key of analysis ``name`` (one of :data:`ANALYSES`) for cell ``cell`` of a study seeded with ``seed``."""
    return threefry.fold_in(threefry.fold_in(jax.random.key(seed), ANALYSES[name]), cell)

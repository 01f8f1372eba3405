"""Seeded random generators: every random draw in the project comes from here.

A generator is derived from (dataset seed, scene index, purpose) through numpy's
``SeedSequence``; the purpose string is turned into integers with SHA-256, never
with Python's ``hash`` (which changes with PYTHONHASHSEED).  No global RNG is used.
"""

from __future__ import annotations

import hashlib

import numpy as np


def purpose_words(purpose: str) -> list[int]:
    """Four 32-bit words from the SHA-256 of ``purpose`` (stable across processes)."""
    digest = hashlib.sha256(purpose.encode("utf-8")).digest()
    return [int.from_bytes(digest[i : i + 4], "little") for i in range(0, 16, 4)]


def derive_seed_sequence(dataset_seed: int, scene_index: int, purpose: str) -> np.random.SeedSequence:
    """The seed sequence for one purpose of one scene.

    Parameters
    ----------
    dataset_seed
        Non-negative dataset seed.
    scene_index
        Scene index, or -1 for dataset-wide draws (for example the asset pool).
    purpose
        A short name of what is drawn, e.g. ``"placement"`` or ``"noise"``.
    """
    if dataset_seed < 0:
        raise ValueError(f"dataset seed must be non-negative, got {dataset_seed}")
    return np.random.SeedSequence([int(dataset_seed), int(scene_index) + 1, *purpose_words(purpose)])


def rng_for(dataset_seed: int, scene_index: int, purpose: str) -> np.random.Generator:
    """A PCG64 generator for (dataset seed, scene index, purpose).

    Examples
    --------
    >>> a = rng_for(7, 3, "placement").random()
    >>> b = rng_for(7, 3, "placement").random()
    >>> a == b
    True
    """
    return np.random.Generator(np.random.PCG64(derive_seed_sequence(dataset_seed, scene_index, purpose)))


def seed_int(dataset_seed: int, scene_index: int, purpose: str) -> int:
    """A 63-bit integer seed (to store in a stage, e.g. the noise seed)."""
    return int(derive_seed_sequence(dataset_seed, scene_index, purpose).generate_state(2, np.uint64)[0] >> np.uint64(1))

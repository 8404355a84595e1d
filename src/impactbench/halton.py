"""The scrambled Halton design: the points of ``scipy.stats.qmc.Halton(d,
scramble=True, rng=rng).random(n)``, bit for bit, without importing
``scipy.stats``.

Importing ``scipy.stats`` takes about half a second (most of it SciPy
building its functions' docstrings), which every ``bench`` run would pay
before its first job. The design itself is a few array operations: per
dimension a van der Corput sequence in the next prime base, its digits
scrambled by random permutations (Owen's randomized Halton, as SciPy does
it). ``tests/test_halton.py`` compares the two over bases, seeds and sizes.
"""

from __future__ import annotations

import math

import numpy as np

_MANTISSA_BITS = 54
"""Digits are scrambled while ``base**-k > 2**-54``: finer ones do not change a double."""


def scrambled_halton(d: int, n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` points of the ``d``-dimensional scrambled Halton design, shape (n, d), in [0, 1).

    Like SciPy, the permutations come from a generator spawned from ``rng``'s seed sequence
    (``rng`` itself is not advanced), drawn dimension by dimension.
    """
    if d < 1 or n < 0:
        raise ValueError(f"need d >= 1 and n >= 0, got d={d}, n={n}")
    spawned = rng.bit_generator.seed_seq.spawn(1)[0]  # type: ignore[attr-defined]
    own = np.random.Generator(type(rng.bit_generator)(spawned))
    columns = [_scrambled_van_der_corput(n, base, _permutations(base, own)) for base in _primes(d)]
    return np.array(columns).T.reshape(n, d)


def _permutations(base: int, rng: np.random.Generator) -> np.ndarray:
    """One shuffled ``range(base)`` per digit that a double resolves."""
    count = math.ceil(_MANTISSA_BITS / math.log2(base)) - 1
    permutations = np.repeat(np.arange(base)[None], count, axis=0)
    for permutation in permutations:
        rng.shuffle(permutation)
    return permutations


def _scrambled_van_der_corput(n: int, base: int, permutations: np.ndarray) -> np.ndarray:
    """Points 0..n-1: digit k of the index in ``base``, permuted, weighs ``base**-(k+1)``."""
    quotient = np.arange(n, dtype=np.int64)
    points = np.zeros(n)
    weight = 1.0 / base
    for permutation in permutations:
        points += permutation[quotient % base] * weight
        quotient //= base
        weight /= base
    return points


def _primes(count: int) -> list[int]:
    """The first ``count`` primes."""
    primes: list[int] = []
    candidate = 2
    while len(primes) < count:
        if all(candidate % p for p in primes if p * p <= candidate):
            primes.append(candidate)
        candidate += 1
    return primes

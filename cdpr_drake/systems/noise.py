"""Noise drawn per sample k, made ahead in blocks.

A sensor's noise at sample k is a pure function of (seed, k): the sample's
own numpy Generator, seeded from both, so that a run is reproducible and a
cloned or restored context replays it. Making one Generator per sample, once
per control period, costs several times what it costs in a loop of them (the
interpreter and numpy are cold between two periods), so NoiseBlocks makes
the draws of k, k + 1, … together and keeps them while k stays in the block:
the same numbers, made at another moment.
"""

from collections.abc import Callable

import numpy as np

# At most this many samples ahead.
MAX_BLOCK = 64


class NoiseBlocks:
    """draw(k) for any k ≥ 0, computed in blocks: draw(j) for j = k … k + n,
    n doubling from 4 up to MAX_BLOCK as long as the samples come in order
    (a short run draws few samples ahead)."""

    def __init__(self, draw: Callable[[int], np.ndarray]):
        self._draw = draw
        self._block: tuple[int, list] = (0, [])

    def __call__(self, k: int) -> np.ndarray:
        start, block = self._block  # one tuple: read together, set together
        if not start <= k < start + len(block):
            size = min(MAX_BLOCK, max(4, 2 * len(block)))
            block = [self._draw(j) for j in range(k, k + size)]
            start = k
            self._block = (start, block)
        return block[k - start]

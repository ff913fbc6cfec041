"""Seeded, restorable streams of unit normal vectors for the FMUs' noise.

numpy only (vendored into MemsGyro.fmu and the electronics FMUs).
"""

from __future__ import annotations

import numpy as np

__all__ = ["NormalStream"]


class NormalStream:
    """Seeded unit normal vectors, one per step, that a rejected step can take back.

    They come from a PCG64 generator in blocks of :attr:`BLOCK` vectors; the generator state at
    the block start and the position in the block are the whole state (:meth:`state`), so a
    restore repeats the draws bit for bit.

    Parameters
    ----------
    seed : int
        Seed of the generator (>= 0); equal seeds give equal streams.
    width : int
        Length of each vector.
    """

    BLOCK = 256

    def __init__(self, seed: int, width: int) -> None:
        if not (isinstance(seed, (int, np.integer)) and seed >= 0):
            raise ValueError(f"noise seed must be an integer >= 0 (got {seed!r})")
        self._width = int(width)
        self._rng = np.random.Generator(np.random.PCG64(int(seed)))
        self._refill()

    def _refill(self) -> None:
        self._block_state = self._rng.bit_generator.state
        self._block = self._rng.standard_normal((self.BLOCK, self._width))
        self._next = 0

    def draw(self) -> np.ndarray:
        """The next unit normal vector (a view: use it before the next draw)."""
        if self._next == self.BLOCK:
            self._refill()
        self._next += 1
        return self._block[self._next - 1]

    def undo(self) -> None:
        """Take back the last :meth:`draw` (a rejected step)."""
        self._next -= 1

    def state(self) -> dict:
        """The stream's state as JSON-able values (the generator at the block start, the
        position in the block)."""
        return {"generator": self._block_state, "next": self._next}

    def restore(self, state: dict) -> None:
        """Restore a :meth:`state`; ``ValueError`` (and no change) if it is not one.

        Parameters
        ----------
        state : dict
            As returned by :meth:`state`.
        """
        try:
            generator, position = state["generator"], state["next"]
            if (set(state) != {"generator", "next"} or type(position) is not int
                    or not 0 <= position <= self.BLOCK):
                raise ValueError
            trial = np.random.PCG64()
            trial.state = generator
        except (KeyError, TypeError, ValueError):
            raise ValueError("not a noise state of this FMU") from None
        self._rng = np.random.Generator(trial)
        self._refill()
        self._next = position

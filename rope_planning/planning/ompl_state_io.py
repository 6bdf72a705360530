"""Copy a RealVectorStateSpace state to and from numpy in one memcpy, not one Python call per element.

The nanobind bindings expose no buffer view of a state, but `RealVectorStateSpace.serialize(buffer,
state)` / `deserialize(state, buffer)` copy the state's S doubles to / from a `void *`, which nanobind
takes as a capsule named "nb_handle". A capsule pointing at a preallocated float64 numpy array makes
a read or write cost ~0.1 us instead of ~5 us (S = 33) / ~13 us (S = 81) for `s[i]` per element
(scripts/bench/bench_planner.py --profile). When the bindings refuse (another ompl build), the per-element
copy is used.
"""

from __future__ import annotations

import ctypes

import numpy as np

_NAME = b"nb_handle"  # nanobind's name for a capsule standing for a void pointer
_capsule_new = ctypes.pythonapi.PyCapsule_New
_capsule_new.restype = ctypes.py_object
_capsule_new.argtypes = [ctypes.c_void_p, ctypes.c_char_p, ctypes.c_void_p]


class StateIO:
    """Reads and writes states [S] (float64) of one OMPL RealVectorStateSpace of dimension `dim`."""

    def __init__(self, space, dim: int):
        self.space, self.dim = space, dim
        self._buf = np.zeros(dim, dtype=np.float64)
        self._cap = _capsule_new(self._buf.ctypes.data, _NAME, None)
        self.fast = self._check()

    def _check(self) -> bool:
        """Round-trip a test state through serialize/deserialize and the element accessors."""
        try:
            if self.space.getSerializationLength() != 8 * self.dim:
                return False
            state = self.space.allocState()  # the bindings expose no freeState: one state per StateIO
            probe = np.arange(1.0, self.dim + 1.0)
            self._buf[:] = probe
            self.space.deserialize(state, self._cap)
            if [state[i] for i in range(self.dim)] != probe.tolist():
                return False
            state[0] = -1.0
            self.space.serialize(self._cap, state)
            return self._buf[0] == -1.0 and self._buf[1:].tolist() == probe[1:].tolist()
        except (TypeError, AttributeError, RuntimeError):
            return False

    def read(self, state) -> np.ndarray:
        """-> a new array [S] with the state's values."""
        if self.fast:
            self.space.serialize(self._cap, state)
            return self._buf.copy()
        return np.fromiter((state[i] for i in range(self.dim)), float, self.dim)

    def write(self, state, x: np.ndarray) -> None:
        """Set the state's values from `x` [S]."""
        if self.fast:
            self._buf[:] = x
            self.space.deserialize(state, self._cap)
            return
        for i, v in enumerate(np.asarray(x, dtype=float).tolist()):
            state[i] = v

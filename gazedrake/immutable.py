"""Immutable values for Drake abstract state.

Drake copies a system's whole state before every unrestricted update, and a
Python ``Value[object]`` copies with ``copy.deepcopy``. The systems here keep
their state as frozen dataclasses that are replaced, never changed, so a
copy can be the value itself: a tick in which nothing happens costs no
copying of particle arrays or records.
"""

import numpy as np


class Immutable:
    """Mixin for frozen dataclasses: copying returns the same object."""

    def __copy__(self):
        return self

    def __deepcopy__(self, memo):
        return self


def frozen_array(values, dtype=float) -> np.ndarray:
    """A read-only numpy copy of ``values``, safe to share between states."""
    array = np.array(values, dtype=dtype)
    array.setflags(write=False)
    return array

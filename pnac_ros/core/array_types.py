"""
The types of the public API: float arrays, array-like inputs, checkpoint state dicts.

numpy's annotations carry the dtype but not the shape; every function states its shapes in
its docstring (theta (n,), A (m, n), b (m,), G (n, n), ...). Inputs that are converted with
``np.asarray(x, dtype=float)`` accept anything array-like (``ArrayLike``: lists, tuples,
scalars, arrays); what the core returns is always a float64 array (``FloatArray``).
"""

from collections.abc import Mapping
from typing import Any, TypeAlias

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ['ArrayLike', 'FloatArray', 'IntArray', 'State', 'StateIn']

FloatArray: TypeAlias = NDArray[np.float64]
IntArray: TypeAlias = NDArray[np.intp]
# ``state_dict`` output: numpy arrays and Python scalars by name (np.savez-friendly), and
# what ``load_state_dict`` reads (a checkpoint's entries, e.g. 0-d arrays or scalars).
State: TypeAlias = dict[str, Any]
StateIn: TypeAlias = Mapping[str, Any]

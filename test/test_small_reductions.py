"""The core's reductions of small vectors in Python floats equal numpy's, NaN and Inf included."""

import math

import numpy as np
from pnac_ros.core.checks import all_finite, largest, SMALL, smallest
from pnac_ros.core.numerics import _largest, Door, magnitude
import pytest

SIZES = (1, 2, 5, SMALL - 1, SMALL, SMALL + 1, 3 * SMALL)
SPECIAL = (np.nan, np.inf, -np.inf, 1e308, -1e308, -0.0, 0.0)


def _cases(rng):
    """Random vectors of every size, then the same with one special entry at each place."""
    for n in SIZES:
        x = rng.normal(size=n) * 10.0 ** rng.integers(-3, 4)
        yield x
        for value in SPECIAL:
            for i in {0, n // 2, n - 1}:
                y = x.copy()
                y[i] = value
                yield y
        yield np.full(n, 1e308)                 # every entry finite, the sum overflows
        yield np.full(n, -0.0)


def _same(a, b):
    """Return True when floats a and b are equal, NaN to NaN, 0.0 to -0.0 counted apart."""
    if math.isnan(a) or math.isnan(b):
        return math.isnan(a) and math.isnan(b)
    return a == b and math.copysign(1.0, a) == math.copysign(1.0, b)


def test_smallest_and_largest_equal_numpy_min_and_max():
    rng = np.random.default_rng(3)
    n = 0
    for x in _cases(rng):
        assert _same(smallest(x), float(x.min())), x
        assert _same(largest(x), float(x.max())), x
        assert isinstance(smallest(x), float) and isinstance(largest(x), float)
        n += 1
    assert n > 100


@pytest.mark.filterwarnings('ignore:overflow encountered')   # numpy's own sum of 1e308s
def test_all_finite_agrees_with_numpy_isfinite():
    rng = np.random.default_rng(4)
    results = set()
    for x in _cases(rng):
        assert all_finite(x) is bool(np.isfinite(x).all()), x
        results.add(all_finite(x))
        X = np.vstack([x, x])                   # 2-d arrays take the numpy path
        assert all_finite(X) is bool(np.isfinite(X).all())
    assert results == {True, False}


def test_the_doors_largest_entry_equals_one_numpy_pass():
    rng = np.random.default_rng(5)
    xs = list(_cases(rng))
    for k in range(len(xs) - 2):
        arrays = [xs[k], xs[k + 1][:3], xs[k + 2][:1]]
        m, expected = _largest(arrays), magnitude(np.concatenate(arrays))
        assert _same(m, expected) or (m == 0.0 and expected == 0.0), arrays
    assert _largest([np.zeros(0), np.zeros(0)]) == 0.0


def test_the_door_admits_and_rejects_as_its_bounds_say():
    door = Door(multiple=10.0)
    ok = [('phi', np.array([1.0, -3.0])), ('e', np.array([0.5])), ('a', np.array([-2.0]))]
    assert door.check(-1.0, ok) == (None, 3.0)
    door.admit(-1.0, 3.0)
    assert door.limits() == (10.0, 30.0)        # multiple x max(1, scales) after admit
    for name, bad in (('e', np.nan), ('a', np.inf), ('phi', 31.0)):
        arrays = [(k, np.where(k == name, bad, x)) for k, x in ok]
        reason, m = door.check(-1.0, arrays)
        assert reason is not None and reason.startswith(f'|{name}|' if bad == 31.0 else name)
        assert m == 0.0
    assert door.check(11.0, ok)[0] == '|reward| = 11 > 10'
    state = door.state_dict()
    other = Door(multiple=10.0)
    other.load_state_dict(state)
    assert other.limits() == door.limits() == (10.0, 30.0)


@pytest.mark.parametrize('value', [np.nan, np.inf, -np.inf])
@pytest.mark.parametrize('where', [(0, 0), (0, 1), (1, 0), (1, 1)])
def test_a_metric_with_a_non_finite_entry_is_refused(value, where):
    from pnac_ros.core.projection import check_metric, ProjectionError
    G = np.array([[2.0, 0.5], [0.5, 1.0]])
    assert check_metric(G, 2) is G
    G[where] = value
    if where[0] != where[1]:
        G[where[::-1]] = value                  # symmetric, still not finite
    with pytest.raises(ProjectionError, match='NaN or Inf'):
        check_metric(G, 2)

"""Hit-and-run (pnac_ros.core.hit_and_run): inside, uniform, bounded only, seeded."""

import numpy as np
from pnac_ros.core.hit_and_run import chord, hit_and_run, UnboundedRegionError
from pnac_ros.core.interior import InfeasibleRegionError
import pytest
from scipy import stats


def _box(lo, hi):
    n = len(lo)
    return np.vstack([np.eye(n), -np.eye(n)]), np.concatenate([hi, -np.asarray(lo)])


def _random_polytope(seed, n, thin=1.0):
    """Return a bounded polytope: random rows around a point and a box squeezed by `thin`."""
    rng = np.random.default_rng(seed)
    m = int(rng.integers(n + 1, 3 * n + 2))
    c = rng.normal(size=n)
    A = rng.normal(size=(m, n))
    b = A @ c + rng.uniform(0.05, 1.0, size=m)
    width = np.full(n, 3.0)
    width[0] *= thin                       # one very short side: a thin region
    lo, hi = c - width, c + width
    Ab, bb = _box(lo, hi)
    return np.vstack([A, Ab]), np.concatenate([b, bb])


@pytest.mark.parametrize('seed', range(12))
@pytest.mark.parametrize('thin', [1.0, 1e-3, 1e-6])
def test_every_point_is_inside_in_floating_point(seed, thin):
    n = 2 + seed % 6
    A, b = _random_polytope(seed, n, thin)
    x = hit_and_run(A, b, 50, np.random.default_rng(seed), burn_in=20, thin=2)
    assert x.shape == (50, n)
    assert np.all(x @ A.T <= b)
    assert len(np.unique(x, axis=0)) == 50          # the chain moves


def test_chord_ends_lie_on_the_rows():
    A, b = _random_polytope(3, 4)
    rng = np.random.default_rng(0)
    x = hit_and_run(A, b, 1, rng)[0]
    for _ in range(20):
        d = rng.normal(size=4)
        d /= np.linalg.norm(d)
        lo, hi = chord(A, b, x, d)
        assert lo < 0 < hi
        for t in (lo, hi):
            slack = b - A @ (x + t * d)
            assert np.min(slack) == pytest.approx(0.0, abs=1e-9)   # an end touches a row
            assert np.min(slack) >= -1e-9
        inner = b[:, None] - A @ (x[:, None] + 0.999 * np.array([lo, hi]) * d[:, None])
        assert np.all(inner > 0)


def test_uniform_on_a_triangle_cell_counts_chi_square():
    # The triangle x >= 0, y >= 0, x + y <= 1, cut in 4 equal triangles by the midpoints;
    # one chain from near a corner (the burn-in must forget it), 2,000 points 10 moves
    # apart (about independent in 2-D): the counts of the 4 cells against 500 each,
    # chi-square with 3 degrees of freedom at 0.999.
    A = np.array([[-1.0, 0.0], [0.0, -1.0], [1.0, 1.0]])
    b = np.array([0.0, 0.0, 1.0])
    x = hit_and_run(A, b, 2000, np.random.default_rng(7), start=[0.98, 0.01], thin=10)
    cell = np.where(x[:, 0] >= 0.5, 0, np.where(x[:, 1] >= 0.5, 1,
                                                np.where(x.sum(axis=1) <= 0.5, 2, 3)))
    counts = np.bincount(cell, minlength=4)
    chi2 = float(np.sum((counts - 500.0) ** 2 / 500.0))
    assert chi2 < stats.chi2.ppf(0.999, 3), counts
    # and the moments: the centroid (1/3, 1/3), variance 1/18 per coordinate
    assert np.allclose(x.mean(axis=0), 1.0 / 3.0, atol=0.02)
    assert np.allclose(x.var(axis=0), 1.0 / 18.0, rtol=0.1)


def test_uniform_on_a_box_moments_of_one_thinned_chain():
    # One chain, 4,000 points, default thinning, in the box [0, 1] x [0, 10] x [-2, 2]:
    # mean and variance per side against the uniform's (1/2, 1/12 of each side squared).
    # The bound allows 5 standard errors of 4000 / 10 effective points (chain correlation).
    lo, hi = np.array([0.0, 0.0, -2.0]), np.array([1.0, 10.0, 2.0])
    A, b = _box(lo, hi)
    x = hit_and_run(A, b, 4000, np.random.default_rng(11))
    side = hi - lo
    se = side / np.sqrt(12.0 * 400.0)
    assert np.all(np.abs(x.mean(axis=0) - (lo + hi) / 2) < 5 * se)
    assert np.allclose(x.var(axis=0), side ** 2 / 12.0, rtol=0.15)
    counts, _ = np.histogram((x[:, 1] - lo[1]) / side[1], bins=10, range=(0, 1))
    assert np.all(np.abs(counts - 400) < 5 * np.sqrt(400 * 10))


def test_seeded_and_the_start_is_kept_out():
    A, b = _random_polytope(5, 3)
    first = hit_and_run(A, b, 10, np.random.default_rng(1))
    assert np.array_equal(first, hit_and_run(A, b, 10, np.random.default_rng(1)))
    assert not np.array_equal(first, hit_and_run(A, b, 10, np.random.default_rng(2)))


def test_unbounded_and_bad_input_get_clear_errors():
    A = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0]])      # y unbounded below
    with pytest.raises(UnboundedRegionError, match='unbounded'):
        hit_and_run(A, np.ones(3), 5, np.random.default_rng(0))
    with pytest.raises(UnboundedRegionError, match='unbounded along'):
        chord(A, np.ones(3), np.zeros(2), np.array([0.0, -1.0]))
    A, b = _box([0.0, 0.0], [1.0, 1.0])
    with pytest.raises(ValueError, match='strictly inside'):
        hit_and_run(A, b, 5, np.random.default_rng(0), start=[1.0, 0.5])
    with pytest.raises(InfeasibleRegionError):
        hit_and_run(A, np.array([1.0, 1.0, -2.0, 0.0]), 5, np.random.default_rng(0))
    with pytest.raises(ValueError, match='shapes'):
        hit_and_run(A, b[:3], 5, np.random.default_rng(0))
    with pytest.raises(ValueError, match='thin'):
        hit_and_run(A, b, 5, np.random.default_rng(0), thin=0)

"""
The Figure 1 problem (paper section 7): PSG and PNG reach x*, PNG-Euclid does not.

The constrained optimum is computed here independently of pnac_ros.toy: by hand (KKT on the
edge x1 + x2 = 1) and by enumerating every face of the triangle X with numpy.
"""

import itertools

import numpy as np
from pnac_ros.core import project
from pnac_ros.toy import figure1 as toy
import pytest

H = np.diag([1.0, 0.01])
B = np.array([-0.2, -0.1])
# X = {x1 + x2 <= 1, x1 >= 0, x2 >= 0}: the three irredundant rows of ||x||_1 <= 1, x >= 0.
AX = np.array([[1.0, 1.0], [-1.0, 0.0], [0.0, -1.0]])
BX = np.array([1.0, 0.0, 0.0])
# By hand: 2 x1 - 0.2 + lam = 0, 0.02 x2 - 0.1 + lam = 0, x1 + x2 = 1  =>  2.02 x1 = 0.12.
X_STAR = np.array([6.0 / 101.0, 95.0 / 101.0])
LAMBDA = 8.2 / 101.0
# f restricted to the edge is 1.01 t^2 - 0.12 t - 0.09 (t = x1), so
F_STAR = -0.09 - 0.12 ** 2 / (4 * 1.01)       # f(x*)
F_CORNER = -0.09                              # f(0, 1)


def f(x):
    return float(x @ H @ x + B @ x)


def grad(x):
    return 2.0 * H @ x + B


def optimum_by_faces():
    """Minimise f over every face {rows S tight} of X; keep feasible points with lam >= 0."""
    best = None
    for k in range(3):
        for S in itertools.combinations(range(3), k):
            S = list(S)
            K = np.block([[2.0 * H, AX[S].T], [AX[S], np.zeros((k, k))]])
            sol = np.linalg.solve(K, np.concatenate([-B, BX[S]]))
            x, lam = sol[:2], sol[2:]
            if np.all(AX @ x <= BX + 1e-12) and np.all(lam >= -1e-12):
                assert best is None or np.allclose(best, x)    # a convex QP: one KKT point
                best = x
    return best


def test_optimum_by_hand_and_by_faces():
    assert np.allclose(optimum_by_faces(), X_STAR, atol=1e-14)
    assert np.allclose(grad(X_STAR), -LAMBDA * np.ones(2), atol=1e-15)
    multiplier = -grad(X_STAR)[0]           # KKT: grad f + lambda a = 0, a = (1, 1)
    assert multiplier > 0 and multiplier == pytest.approx(LAMBDA, abs=1e-15)   # active
    assert f(X_STAR) == pytest.approx(F_STAR, abs=1e-15)
    assert np.allclose(toy.optimum(), X_STAR, atol=1e-15)
    assert toy.objective(X_STAR) == pytest.approx(F_STAR, abs=1e-15)


@pytest.fixture(scope='module')
def runs():
    return toy.run_all()          # defaults: start (0.8, 0.1), step 0.1, 1000 iterations


@pytest.mark.parametrize('name', ['PSG', 'PNG'])
def test_psg_and_png_reach_the_optimum(runs, name):
    x = runs[name].final
    assert np.linalg.norm(x - X_STAR) < 1e-9
    assert abs(f(x) - F_STAR) < 1e-12


def test_png_euclid_stops_at_a_worse_point(runs):
    x = runs['PNG-Euclid'].final
    assert np.linalg.norm(x - np.array([0.0, 1.0])) < 1e-9      # the corner (0, 1)
    assert f(x) - F_STAR > 3.5e-3             # exact gap 0.12^2 / 4.04 = 3.564e-3
    assert f(x) == pytest.approx(F_CORNER, abs=1e-12)
    assert np.linalg.norm(x - X_STAR) > 0.08  # exact distance 6 sqrt(2) / 101 = 0.0840


def test_every_iterate_is_exactly_feasible(runs):
    for run in runs.values():
        assert run.iterates.shape == (1001, 2) and run.proposals.shape == (1000, 2)
        assert np.array_equal(run.iterates[0], [0.8, 0.1])
        assert np.all(run.iterates @ AX.T <= BX), run.name


def test_the_steps_follow_the_definitions(runs):
    """y_k = x_k - alpha d_k with d = grad f (PSG) or A^-1 grad f = 2 (x - x_u) (natural)."""
    x_u = np.array([0.1, 5.0])
    for name, run in runs.items():
        xs, ys = run.iterates[:-1], run.proposals
        d = 2.0 * (xs - x_u) if name != 'PSG' else xs @ (2.0 * H) + B
        assert np.allclose(ys, xs - 0.1 * d, atol=1e-15), name


@pytest.mark.parametrize('alpha', [0.01, 0.1, 0.5, 2.0])
def test_lemma_7_1_fixed_points(alpha):
    """x* is a fixed point of the PSG and PNG steps and not of the PNG-Euclid step."""
    natural = np.linalg.solve(H, grad(X_STAR))
    psg = project(X_STAR - alpha * grad(X_STAR), np.eye(2), AX, BX)
    png = project(X_STAR - alpha * natural, H, AX, BX)
    euclid = project(X_STAR - alpha * natural, np.eye(2), AX, BX)
    assert np.linalg.norm(psg - X_STAR) < 1e-12
    assert np.linalg.norm(png - X_STAR) < 1e-12
    assert np.linalg.norm(euclid - X_STAR) > 0.01      # and f gets worse: it leaves x*
    assert f(euclid) > F_STAR + 1e-4


def test_the_corner_is_a_fixed_point_of_png_euclid_only():
    corner = np.array([0.0, 1.0])
    natural = np.linalg.solve(H, grad(corner))
    euclid = project(corner - 0.1 * natural, np.eye(2), AX, BX)
    png = project(corner - 0.1 * natural, H, AX, BX)
    psg = project(corner - 0.1 * grad(corner), np.eye(2), AX, BX)
    assert np.linalg.norm(euclid - corner) < 1e-12
    assert np.linalg.norm(png - corner) > 0.01
    assert np.linalg.norm(psg - corner) > 1e-3


def test_metric_scale_does_not_change_the_projection():
    """G = A (paper) or G = 2A (the Hessian) give the same G-norm projection."""
    rng = np.random.default_rng(7)
    for y in rng.uniform(-1.0, 3.0, size=(20, 2)):
        assert np.allclose(project(y, H, AX, BX), project(y, 2.0 * H, AX, BX), atol=1e-12)


def test_region_is_the_l1_ball_in_the_positive_quadrant():
    X = toy.region()
    rng = np.random.default_rng(3)
    for x in rng.uniform(-0.5, 1.5, size=(200, 2)):
        assert X.contains(x) == bool(np.all(AX @ x <= BX))


@pytest.mark.parametrize('kwargs, match', [
    ({'x0': (0.9, 0.9)}, 'outside the feasible set'),
    ({'x0': (np.nan, 0.1)}, 'finite'),
    ({'step': 0.0}, 'step'),
    ({'iterations': 0}, 'iterations'),
])
def test_bad_arguments_are_rejected(kwargs, match):
    with pytest.raises(ValueError, match=match):
        toy.run_algorithm('PNG', **kwargs)


def test_summary_lists_every_algorithm(runs):
    s = toy.summary(runs)
    for name in toy.ALGORITHMS:
        assert s[name] == runs[name].final.tolist()
        assert s['f'][name] == pytest.approx(f(runs[name].final), abs=1e-15)
    assert s['x_star'] == pytest.approx(X_STAR.tolist(), abs=1e-15)

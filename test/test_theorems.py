"""Theorem 5.1, Lemma 6.1 and Lemma 7.1 of the paper, checked numerically."""

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
from pnac_ros.core import project, Projector
from polytopes import enumerate_qp, random_problem
from scipy.optimize import minimize


seeds = st.integers(0, 2**32 - 1)


def grad_conjugate(z, G, A=None, b=None):
    """
    Compute grad psi*(z) = argmax_x x^T z - psi(x), psi = x^T G x / 2 (+ indicator of X).

    Computed independently of the projection code (eq. 3, 4).
    Unconstrained: BFGS on the concave objective. Constrained: active-set enumeration.
    """
    if A is not None:
        return enumerate_qp(G, -z, A, b)
    res = minimize(lambda x: 0.5 * x @ G @ x - x @ z, np.zeros(len(z)),
                   jac=lambda x: G @ x - z, method='BFGS', options={'gtol': 1e-12})
    return res.x


def quadratic(seed, n):
    rng = np.random.default_rng(seed)
    M = rng.normal(size=(n, n))
    H = M @ M.T + 0.5 * np.eye(n)
    c = rng.normal(size=n) * 3.0
    return c, (lambda x: H @ x + c), H


@settings(max_examples=30)
@given(seed=seeds, n=st.integers(1, 6), alpha=st.floats(0.01, 1.0))
def test_theorem_5_1_the_actors_natural_gradient_step_is_mirror_descent(seed, n, alpha):
    """
    Mirror descent with psi = x^T G x / 2 (eq. 1, solved by BFGS) = the product's step (eq. 2).

    The actor ascends J = -f with the natural gradient w = G^-1 grad J; every variant,
    in a region the step stays inside, lands on the mirror-descent point.
    """
    from pnac_ros.core import Actor
    _, grad, _ = quadratic(seed, n)
    _, _, G, x, _ = random_problem(seed, n, cond=50.0)
    mirror = grad_conjugate(G @ x - alpha * grad(x), G)          # eq. (1) on f
    w = np.linalg.solve(G, -grad(x))                              # natural gradient of J
    reach = 10.0 * (1.0 + np.abs(x).max() + np.abs(mirror).max())
    A, b = np.vstack([np.eye(n), -np.eye(n)]), np.full(2 * n, reach)    # never binding
    for variant in ('nac', 'pnac', 'pnac-e'):
        step = Actor(n, variant, alpha, A, b).step(x, w, G)
        assert step.status in ('unconstrained', 'inside')
        assert np.allclose(step.theta, mirror, atol=1e-6 * (1 + np.linalg.norm(mirror)))


def test_theorem_5_1_the_figure_1_png_iterates_are_mirror_descent_iterates():
    """The toy's PNG (G = A, in a region it never leaves) walks the mirror-descent path."""
    from pnac_ros.toy import figure1 as toy
    from pnac_ros.core import SafeRegionBuilder
    big = (SafeRegionBuilder(['x1', 'x2']).bounds('x1', -100.0, 100.0)
           .bounds('x2', -100.0, 100.0).build())
    run = toy.run_algorithm('PNG', x0=(0.8, 0.1), step=0.1, iterations=25, X=big)
    G = np.diag([1.0, 0.01])        # f = x^T G x + (-0.2, -0.1) x, metric G (written out)
    x = np.array([0.8, 0.1])
    for k in range(25):
        x = grad_conjugate(G @ x - 0.1 * (2.0 * G @ x - [0.2, 0.1]), G)
        assert np.allclose(run.iterates[k + 1], x, atol=1e-6), k
    assert np.linalg.norm(x - [0.1, 5.0]) < np.linalg.norm([0.7, 4.9])   # toward x_u


@settings(max_examples=30)
@given(seed=seeds, n=st.integers(1, 4), alpha=st.floats(0.01, 1.0))
def test_projected_mirror_descent_is_png_step(seed, n, alpha):
    """With the indicator of X added to psi, mirror descent is eq. (6): Pi^G of the step."""
    _, grad, _ = quadratic(seed, n)
    A, b, G, _, x = random_problem(seed, n, cond=50.0)     # x: a strictly feasible point
    mirror = grad_conjugate(G @ x - alpha * grad(x), G, A, b)
    png = project(x - alpha * np.linalg.solve(G, grad(x)), G, A, b)
    assert np.all(A @ png <= b)
    assert np.allclose(mirror, png, atol=1e-5 * (1 + np.linalg.norm(png)))


def constrained_minimiser(H, c, A, b):
    """Minimise 0.5 x^T H x + c^T x over A x <= b, by active-set enumeration."""
    return enumerate_qp(H, c, A, b)


@settings(max_examples=25)
@given(seed=seeds, n=st.integers(2, 4))
def test_lemma_7_1_png_and_psg_share_fixed_points(seed, n):
    lin, grad, H = quadratic(seed, n)
    A, b, G, _, c = random_problem(seed, n, cond=50.0)
    x_star = constrained_minimiser(H, lin, A, b)
    # Snap to an exactly feasible point (the reference meets constraints to round-off).
    x_star = project(x_star, np.eye(n), A, b)
    tol = 1e-5 * (1 + np.linalg.norm(x_star))
    for alpha in (1e-3, 1e-2, 1e-1):
        psg = project(x_star - alpha * grad(x_star), np.eye(n), A, b)
        png = project(x_star - alpha * np.linalg.solve(G, grad(x_star)), G, A, b)
        assert np.linalg.norm(psg - x_star) < tol
        assert np.linalg.norm(png - x_star) < tol
    # A feasible point that is not optimal is a fixed point of neither.
    x = c
    if np.linalg.norm(x - x_star) > 1e-2:
        alpha = 0.1
        assert np.linalg.norm(project(x - alpha * grad(x), np.eye(n), A, b) - x) > 1e-8
        assert np.linalg.norm(
            project(x - alpha * np.linalg.solve(G, grad(x)), G, A, b) - x) > 1e-8


def test_png_iterates_converge_to_the_psg_fixed_point():
    lin, grad, H = quadratic(3, 4)
    A, b, _, _, c = random_problem(3, 4)
    x_psg, x_png = c.copy(), c.copy()
    step = 1.0 / np.max(np.linalg.eigvalsh(H))
    pi = Projector(A, b)
    for _ in range(1000):
        x_psg = pi(x_psg - step * grad(x_psg), np.eye(4))
        x_png = pi(x_png - 0.5 * np.linalg.solve(H, grad(x_png)), H)
    x_star = constrained_minimiser(H, lin, A, b)
    assert np.allclose(x_psg, x_star, atol=1e-5)
    assert np.allclose(x_png, x_star, atol=1e-5)

"""The G-norm projection: exact feasibility, optimality, idempotence and defined errors."""

import threading

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
from pnac_ros.core import InfeasibleRegionError, project, ProjectionError, Projector
from pnac_ros.core.plain_projection import projector_for
from pnac_ros.core.qp_solvers import SolverAnswer, SolverFailure
from polytopes import enumerate_projection, kkt_residual, random_problem
import pytest

seeds = st.integers(0, 2**32 - 1)
BACKENDS = ('daqp', 'osqp')      # every solver the projection can use


@pytest.mark.parametrize('solver', BACKENDS)
@settings(max_examples=150)
@given(seed=seeds, n=st.integers(1, 24))
def test_exactly_feasible_and_optimal(solver, seed, n):
    A, b, G, y, _ = random_problem(seed, n)
    x, cert = project(y, G, A, b, certificate=True, solver=solver)
    assert np.all(A @ x <= b), 'a row is violated in floating point'
    assert cert.min_margin >= 0.0
    assert kkt_residual(x, y, G, A, b) < 1e-6


@pytest.mark.parametrize('solver', BACKENDS)
@settings(max_examples=60)
@given(seed=seeds, n=st.integers(1, 3))
def test_matches_active_set_enumeration(solver, seed, n):
    A, b, G, y, _ = random_problem(seed, n, m=int(np.random.default_rng(seed).integers(
        n + 1, 2 * n + 3)))
    x = project(y, G, A, b, solver=solver)
    ref = enumerate_projection(y, G, A, b)
    scale = 1.0 + np.linalg.norm(ref)
    assert np.linalg.norm(x - ref) <= 1e-7 * scale


@pytest.mark.parametrize('solver', BACKENDS)
@settings(max_examples=60)
@given(seed=seeds, n=st.integers(1, 24))
def test_idempotent_and_inside_unchanged(solver, seed, n):
    A, b, G, y, c = random_problem(seed, n)
    projector = Projector(A, b, solver=solver)
    x = projector(y, G)
    again, cert = projector(x, G, certificate=True)
    assert cert.status == 'inside'
    assert np.array_equal(again, x)
    inside, cert = projector(c, G, certificate=True)     # c is strictly interior
    assert cert.status == 'inside' and cert.iterations == 0
    assert np.array_equal(inside, c)


@pytest.mark.parametrize('solver', BACKENDS)
@settings(max_examples=40)
@given(seed=seeds, n=st.integers(2, 12))
def test_cached_projector_matches_fresh_solve(solver, seed, n):
    A, b, G, _, c = random_problem(seed, n)
    rng = np.random.default_rng(seed + 1)
    projector = Projector(A, b, solver=solver)
    for _ in range(5):
        y = c + 4.0 * rng.normal(size=n)
        M = rng.normal(size=(n, n))
        G = M @ M.T + 0.1 * np.eye(n)
        cached, fresh = projector(y, G), project(y, G, A, b, solver=solver)
        assert np.all(A @ cached <= b)
        assert kkt_residual(cached, y, G, A, b) < 1e-6        # optimal, not only feasible
        assert np.linalg.norm(cached - fresh) <= 1e-6 * (1.0 + np.linalg.norm(fresh))


def test_identity_metric_is_euclidean_projection_onto_box():
    A = np.vstack([np.eye(3), -np.eye(3)])
    b = np.array([1.0, 2.0, 3.0, 1.0, 2.0, 3.0])
    y = np.array([5.0, -0.5, -7.0])
    assert np.allclose(project(y, np.eye(3), A, b), np.clip(y, -b[:3], b[:3]), atol=1e-12)


def test_metric_changes_the_answer():
    A, b = np.array([[1.0, 1.0]]), np.array([1.0])
    y = np.array([0.5, 3.0])
    # Closed forms on the line x1 + x2 = 1: x1 - y1 = (g2 / g1) (x2 - y2).
    for g1, g2 in ((1.0, 1.0), (1.0, 0.01), (0.01, 1.0)):
        x = project(y, np.diag([g1, g2]), A, b)
        x1 = (g1 * y[0] + g2 * (1.0 - y[1])) / (g1 + g2)
        assert np.allclose(x, [x1, 1.0 - x1], atol=1e-9)
        assert x[0] + x[1] <= 1.0


class _FakeSolver:
    """Stand-in for a QP solver, to drive the projection with a misbehaving one."""

    def __init__(self, x, m, status='solved', polish=1, lam=None, fail=None):
        self.x, self.status, self.polished, self.fail = x, status, polish == 1, fail
        self.lam = np.zeros(m) if lam is None else np.asarray(lam, dtype=float)
        self.calls = 0

    def solve(self, y, G, tight=False):
        self.calls += 1
        if self.fail:
            raise SolverFailure(self.fail)
        return SolverAnswer(self.x.copy(), self.lam, self.status, 7, self.polished)


class _LyingProjector(Projector):
    """A projector whose solvers (`lying`: which ones; default both) answer `answer`."""

    def __init__(self, A, b, answer, solver='auto', lying=('daqp', 'osqp'), **kw):
        super().__init__(A, b, solver=solver)
        for name in lying:
            self._solvers[name] = _FakeSolver(np.array(answer, dtype=float), len(self.b),
                                              **kw)


def test_polished_answer_outside_by_round_off_is_repaired_exactly():
    A = np.vstack([np.eye(2), -np.eye(2)])
    b = np.ones(4)
    # The solver's polished answer meets the KKT conditions to round-off but lies 1e-10
    # outside the box: the repair moves it inside, by about that much.
    projector = _LyingProjector(A, b, [1.0 + 1e-10, 0.3], polish=1, lam=[2.0, 0, 0, 0])
    x, cert = projector(np.array([3.0, 0.3]), np.eye(2), certificate=True)
    assert np.all(A @ x <= b)
    assert cert.refined and cert.repaired
    assert cert.violation_before_repair == pytest.approx(1e-10, rel=1e-3)
    assert 0.0 <= cert.repair_t < 1.0 and 0.0 < cert.repair_distance < 1e-9


def test_polished_answer_that_fails_kkt_is_replaced_by_the_exact_projection():
    A = np.vstack([np.eye(2), -np.eye(2)])
    b = np.ones(4)
    projector = _LyingProjector(A, b, [1.0 + 1e-6, 0.2], polish=1, lam=[2.0, 0, 0, 0])
    x, cert = projector(np.array([3.0, 0.3]), np.eye(2), certificate=True)
    assert np.all(A @ x <= b)
    assert np.linalg.norm(x - [1.0, 0.3]) < 1e-12


@pytest.mark.parametrize('G', [np.eye(2), np.array([[2.0, 0.7], [0.7, 0.5]])])
def test_solver_answer_far_outside_never_escapes_and_is_replaced_by_the_optimum(G):
    A = np.vstack([np.eye(2), -np.eye(2)])
    b = np.ones(4)
    y = np.array([3.0, 0.3])
    x, cert = _LyingProjector(A, b, [1e6, -3e7])(y, G, certificate=True)
    assert np.all(A @ x <= b)
    # not just some feasible point: the G-norm projection itself (KKT, brute force)
    assert kkt_residual(x, y, G, A, b) < 1e-9
    ref = enumerate_projection(y, G, A, b)
    assert np.linalg.norm(x - ref) <= 1e-9
    assert cert.refined and cert.min_margin >= 0.0


@pytest.mark.parametrize('kw', [{'fail': 'maximum iterations reached'}, {'polish': 1}])
def test_solver_failure_or_nan_raises(kw):
    A, b = np.vstack([np.eye(2), -np.eye(2)]), np.ones(4)
    answer = [0.5, 0.5] if 'fail' in kw else [np.nan, 0.0]
    with pytest.raises(ProjectionError):
        _LyingProjector(A, b, answer, **kw)(np.array([3.0, 0.0]), np.eye(2))


@pytest.mark.parametrize('kw', [{'fail': 'DAQP: cycling'}, {'polish': 1}])
def test_a_failing_daqp_falls_back_to_osqp_and_says_so(kw):
    A, b = np.vstack([np.eye(2), -np.eye(2)]), np.ones(4)
    answer = [0.5, 0.5] if 'fail' in kw else [np.nan, 0.0]
    projector = _LyingProjector(A, b, answer, solver='daqp', lying=('daqp',), **kw)
    x, cert = projector(np.array([3.0, 0.3]), np.eye(2), certificate=True)
    assert cert.solver == 'osqp' and projector.fallbacks == 1
    assert np.all(A @ x <= b) and np.linalg.norm(x - [1.0, 0.3]) < 1e-9


def test_a_real_osqp_failure_is_a_projection_error():
    A, b, G, y, _ = random_problem(3, 12)
    with pytest.raises(ProjectionError, match='OSQP did not solve the projection'):
        Projector(A, b, solver='osqp', max_iter=1)(y, G)


def test_auto_picks_daqp_for_small_dense_problems_and_osqp_for_large_ones():
    from pnac_ros.core.qp_solvers import AUTO_DAQP_MAX_N, choose
    assert choose('auto', 24, 48) == 'daqp' and choose('osqp', 2, 5) == 'osqp'
    assert choose('auto', AUTO_DAQP_MAX_N + 1, 10) == 'osqp'
    A, b, G, y, _ = random_problem(5, 12)
    for solver, used in (('auto', 'daqp'), ('daqp', 'daqp'), ('osqp', 'osqp')):
        x, cert = project(y, G, A, b, certificate=True, solver=solver)
        assert cert.solver == used and np.all(A @ x <= b)
    with pytest.raises(ProjectionError, match='solver must be one of'):
        Projector(A, b, solver='cvxpy')


@pytest.mark.parametrize('y, G, match', [
    (np.array([np.nan, 0.0]), np.eye(2), 'y contains NaN'),
    (np.array([np.inf, 0.0]), np.eye(2), 'y contains NaN or Inf'),
    (np.array([2.0, 0.0]), np.array([[1.0, 0.5], [0.0, 1.0]]), 'not symmetric'),
    (np.array([2.0, 0.0]), np.diag([1.0, -1.0]), 'not positive definite'),
    (np.array([2.0, 0.0]), np.diag([1.0, 0.0]), 'not positive definite'),
    (np.array([2.0, 0.0]), np.eye(3), 'shape'),
    (np.array([2.0, 0.0, 1.0]), np.eye(2), 'length'),
    (np.array([2.0, 0.0]), np.array([[1.0, np.nan], [np.nan, 1.0]]), 'G contains'),
])
def test_bad_inputs_are_clear_errors(y, G, match):
    A, b = np.vstack([np.eye(2), -np.eye(2)]), np.ones(4)
    with pytest.raises(ProjectionError, match=match):
        project(y, G, A, b)


def test_empty_region_is_reported():
    A = np.array([[1.0, 0.0], [-1.0, 0.0]])
    b = np.array([-1.0, -1.0])     # x1 <= -1 and x1 >= 1
    with pytest.raises(InfeasibleRegionError):
        project(np.array([0.0, 0.0]), np.eye(2), A, b)


def test_region_shape_errors():
    with pytest.raises(ProjectionError, match='do not form'):
        project(np.zeros(2), np.eye(2), np.eye(2), np.ones(3))
    with pytest.raises(ProjectionError, match='A contains'):
        project(np.zeros(2), np.eye(2), np.array([[np.nan, 0.0]]), np.ones(1))


def test_failed_polish_falls_back_to_exact_active_set_refinement():
    A, b, G, y, _ = random_problem(7, 6)
    exact = project(y, G, A, b)
    rough = exact + 1e-4 * np.random.default_rng(0).normal(size=6)   # a loose ADMM answer
    x, cert = _LyingProjector(A, b, rough, polish=0)(y, G, certificate=True)
    assert cert.refined
    assert np.all(A @ x <= b)
    assert np.linalg.norm(x - exact) <= 1e-8 * (1.0 + np.linalg.norm(exact))


@settings(max_examples=40)
@given(seed=seeds, n=st.integers(1, 12))
def test_point_just_outside_is_projected_exactly_without_the_solver(seed, n):
    A, b, G, _, c = random_problem(seed, n)
    rng = np.random.default_rng(seed)
    d = rng.normal(size=n)
    if not np.any(A @ d > 0):
        d = -d
    Ad = A @ d
    t = np.min((b - A @ c)[Ad > 0] / Ad[Ad > 0])        # where c + t d meets the boundary
    y = c + t * d
    y = y + 1e-7 * A[int(np.argmax(A @ y - b))]         # a hair outside that row
    x, cert = project(y, G, A, b, certificate=True)
    assert cert.status == 'active-set' and cert.iterations == 0
    assert np.all(A @ x <= b)
    assert kkt_residual(x, y, G, A, b) < 1e-6
    if n <= 3:
        ref = enumerate_projection(y, G, A, b)
        assert np.linalg.norm(x - ref) <= 1e-8 * (1.0 + np.linalg.norm(ref))


def test_project_reuses_a_regions_projector_until_its_arrays_change():
    A, b, G, y, _ = random_problem(11, 4)
    first = projector_for(A, b)
    assert projector_for(A, b) is first                       # the same, unchanged arrays
    assert np.array_equal(project(y, G, A, b), Projector(A, b)(y, G))
    b *= 0.5                                                  # the region changed in place
    assert projector_for(A, b) is not first
    x = project(y, G, A, b)
    assert np.array_equal(x, Projector(A.copy(), b.copy())(y, G)) and np.all(A @ x <= b)
    A[0] = -A[0]
    assert np.all(A @ project(y, G, A, b) <= b)
    # lists are not kept (no identity to find them by), and give the same answer
    assert np.array_equal(project(y, G, A.tolist(), b.tolist()), project(y, G, A, b))
    # unchanged means the same bytes: a zero turned -0.0 (== 0.0) makes a new one, same answer
    A3, b3 = np.vstack([A, np.zeros(A.shape[1])]), np.append(b, 1.0)
    third = projector_for(A3, b3)
    A3[-1] = -0.0
    assert projector_for(A3, b3) is not third
    assert np.array_equal(project(y, G, A3, b3), third(y, G))


def test_each_thread_keeps_its_own_projectors_and_only_the_recent_ones():
    A, b, _, _, _ = random_problem(12, 3)
    mine, theirs = projector_for(A, b), []
    worker = threading.Thread(target=lambda: theirs.append(projector_for(A, b)))
    worker.start()
    worker.join(timeout=30)
    assert theirs and theirs[0] is not mine and projector_for(A, b) is mine
    others = [random_problem(100 + i, 3)[:2] for i in range(16)]    # 16 newer regions
    for A2, b2 in others:
        projector_for(A2, b2)
    assert projector_for(A, b) is not mine                    # the oldest was dropped
    assert projector_for(*others[-1]) is projector_for(*others[-1])


def test_daqp_solves_against_a_backed_off_b_and_its_answers_need_no_repair(monkeypatch):
    from pnac_ros.core import qp_solvers
    A, b = np.vstack([np.eye(2), -np.eye(2)]), np.array([1.0, 1.0, 0.5, 0.5])
    # S = 1 + max |b_i| / |a_i| = 2; delta_i = BACK_OFF (|b_i| + |a_i|_1 S)
    assert np.allclose(qp_solvers.back_off(A, b),
                       qp_solvers.BACK_OFF * np.array([3.0, 3.0, 2.5, 2.5]), rtol=0, atol=1e-28)
    problems = [random_problem(700 + seed, 2 + seed % 4) for seed in range(80)]

    def answers():
        return [Projector(A, b, solver='daqp')(y, G, certificate=True)
                for A, b, G, y, _ in problems]
    backed_off = answers()
    monkeypatch.setattr(qp_solvers, 'BACK_OFF', 0.0)        # as it was: no back-off
    before = answers()
    outside = [k for k, (_, cert) in enumerate(backed_off) if cert.status != 'inside']
    assert len(outside) >= 70
    worst = [0.0, 0.0]
    for k in outside:
        A, b, G, y, _ = problems[k]
        exact, scale = enumerate_projection(y, G, A, b), 1.0 + np.max(np.abs(b))
        x, cert = backed_off[k]
        assert cert.solver == 'daqp' and np.all(A @ x <= b)
        for j, answer in enumerate((backed_off, before)):
            worst[j] = max(worst[j], np.linalg.norm(answer[k][0] - exact) / scale)
    # measured here: 3.3e-12 with the back-off, 1.2e-10 without (where a repair moved one)
    assert worst[0] <= 1e-11, worst
    repaired = [sum(answer[k][1].repaired for k in outside) for answer in (backed_off, before)]
    assert repaired[0] <= len(outside) // 10 < repaired[1], repaired

"""The uBot safe region: linear model, certificate, shipped YAML and its simulation check."""

import argparse
from pathlib import Path
import signal

import numpy as np
from pnac_ros.config.regions import load_reference, load_safe_region
from pnac_ros.sims import ubot_linear as lin
from pnac_ros.sims import ubot_region
from pnac_ros.sims.ubot import UBOT, UBotBalanceEnv
import pybullet as p
import pytest

SHIPPED = 'ubot_safe_region.yaml'


@pytest.fixture(scope='module')
def quick(tmp_path_factory):
    """Run the command in quick mode once, writing its YAML to a temporary file."""
    parser = argparse.ArgumentParser()
    ubot_region.add_arguments(parser)
    path = tmp_path_factory.mktemp('ubot') / 'region.yaml'
    rc = ubot_region.run(parser.parse_args(['ubot', '--quick', '--json', '--write', str(path)]))
    return rc, path


def rows(A, b):
    """Return the rows [a | b] scaled to unit norm, sorted: comparable across files."""
    M = np.hstack([A, b[:, None]]) / np.linalg.norm(A, axis=1)[:, None]
    return M[np.lexsort(M.T[::-1])]


def test_mass_matrix_and_gravity_match_pybullet():
    env = UBotBalanceEnv()
    try:
        M = p.calculateMassMatrix(env._body, [0.0, 0.0, 0.0], physicsClientId=env._client)
        assert np.allclose(M, lin.mass_matrix(), atol=1e-12)
        h = 1e-6                     # holding torque = dV/dq = K q near upright
        grav = [np.array(p.calculateInverseDynamics(env._body, [0.0, s * h, s * h / 2],
                                                    [0.0] * 3, [0.0] * 3,
                                                    physicsClientId=env._client))
                for s in (1, -1)]
        assert np.allclose((grav[0] - grav[1]) / (2 * h),
                           lin.stiffness() @ [0.0, 1.0, 0.5], atol=1e-6)
    finally:
        env.close()


def test_euler_model_is_the_simulator_step_and_zoh_is_close():
    err_F, err_G = ubot_region._step_map_error(UBOT)
    assert err_F < 1e-8 and err_G < 1e-8
    (Fz, Gz), (Fe, Ge) = lin.discrete_model(method='zoh'), lin.discrete_model(method='euler')
    assert np.abs(Fz - Fe).max() < 0.05 and np.abs(Gz - Ge).max() < 1e-3
    assert lin.pole_radius(0.0, 0.0, Fz, Gz) > 1.0        # open loop: unstable
    A, B = lin.continuous_model()
    assert np.allclose(lin.poly_basis(Fz, Gz)[1][0], 0.0)  # monic family: constant degree


def test_shipped_yaml_is_the_derived_polygon_and_loads():
    region, theta0 = load_safe_region(SHIPPED)
    A, b, labels = ubot_region.design_polygon(UBOT)
    assert np.allclose(rows(region.A, region.b), rows(A, b), atol=1e-12)
    assert region.contains(theta0)
    assert np.allclose(theta0, ubot_region.INITIAL_GAINS)
    assert np.all(region.margins(theta0) / np.linalg.norm(region.A, axis=1) > 0.5)


def test_shipped_polygon_is_certified_with_margin():
    region, _ = load_safe_region(SHIPPED)
    cert = lin.certify(region.A, region.b, ubot_region.R_CERT)
    assert cert['certified']
    V = np.array(cert['vertices'])
    assert len(V) == 5
    for method in ('zoh', 'euler'):
        F, G = lin.discrete_model(method=method)
        assert np.all(lin.pole_radius(V[:, 0], V[:, 1], F, G) < ubot_region.R_CERT - 0.005)
        assert not cert['models'][method]['edge_crossing']
        assert cert['models'][method]['interior'] < ubot_region.R_CERT
    # the region is not trivially small: it reaches close to the certified radius
    assert max(m['boundary'] for m in cert['models'].values()) > ubot_region.R_CERT - 0.02


def test_certificate_rejects_a_polygon_that_leaves_the_stable_set():
    region, _ = load_safe_region(SHIPPED)
    wider = region.b + np.where(region.b > 0, 0.3, -0.3) * np.abs(region.b)
    assert not lin.certify(region.A, wider, ubot_region.R_CERT)['certified']


def test_edge_crossing_between_two_stable_vertices():
    # Two Schur-stable cubics (radius < 0.85) whose segment reaches radius 0.973.
    pa, pb = np.array([1, 1.006, 0.958, 0.452]), np.array([1, -1.485, 0.823, -0.19])
    assert max(np.abs(np.roots(pa)).max(), np.abs(np.roots(pb)).max()) < 0.85
    assert lin._crosses(pa, pb - pa, 0.95)
    assert not lin._crosses(pa, pb - pa, 0.99)


def test_lean_row_is_the_steady_lean_bound():
    kp = lin.lean_bound(ubot_region.LEAN_FRACTION)
    assert abs(lin.steady_lean(kp)) == pytest.approx(UBOT.fall_angle / 3, rel=1e-9)
    assert abs(lin.steady_lean(0.9 * kp)) > UBOT.fall_angle / 3
    region, _ = load_safe_region(SHIPPED)
    assert not region.contains([kp - 1.0, 2.0])


def test_quick_derivation_reproduces_the_region_and_checks_it(quick):
    rc, path = quick
    assert rc == 0
    region, theta0 = load_safe_region(path)
    shipped, theta_shipped = load_safe_region(SHIPPED)
    assert np.allclose(rows(region.A, region.b), rows(shipped.A, shipped.b), atol=1e-12)
    assert np.array_equal(theta0, theta_shipped)
    assert '0 falls' in path.read_text()
    reference, note = load_reference(path)          # the shipped reference is carried over
    shipped_reference, shipped_note = load_reference(SHIPPED)
    assert reference is not None and np.array_equal(reference, shipped_reference)
    assert note == shipped_note and 'bench/reference_optimum.py' in note
    free, free_note = load_reference(path, noise_free=True)     # and the noise-free one
    shipped_free, shipped_free_note = load_reference(SHIPPED, noise_free=True)
    assert free is not None and np.array_equal(free, shipped_free)
    assert free_note == shipped_free_note and '--noise-free' in free_note


def _catches(status, signum):
    """Return True if a /proc/<pid>/status text says that the process catches `signum`."""
    mask = next(line.split()[1] for line in status.splitlines() if line.startswith('SigCgt:'))
    return bool(int(mask, 16) >> (signum - 1) & 1)


def test_simulation_workers_do_not_inherit_the_callers_signal_handlers():
    """A worker that caught SIGTERM (rclpy's handler) would outlive the pool's shutdown."""
    from rclpy.signals import install_signal_handlers, uninstall_signal_handlers
    status = Path('/proc/self/status')
    install_signal_handlers()
    try:
        assert _catches(status.read_text(), signal.SIGTERM)     # the caller does
        with ubot_region._pool(1) as pool:
            worker = pool.submit(Path.read_text, status).result(timeout=60)
    finally:
        uninstall_signal_handlers()
    assert not _catches(worker, signal.SIGTERM)


def test_simulation_check_figures():
    d = ubot_region.derive_ubot_region(quick=True, workers=2)
    assert d['certificate']['certified'] and d['inside']['falls'] == 0
    assert d['inside']['peak_pitch'] < UBOT.fall_angle
    assert sum(x['points_falling'] for x in d['outside']) >= 3   # unsafe gains nearby
    region, _ = load_safe_region(SHIPPED)
    assert region.contains(d['optimum']['gains'])
    assert d['optimum']['mean_return'] > d['initial_mean_return'] + 0.2

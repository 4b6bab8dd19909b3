"""The FES arm task: muscle physics, pybullet arm, gymnasium API, safe region and PD gains."""

import math

import gymnasium
from gymnasium.utils.env_checker import check_env
import numpy as np
from pnac_ros.config.regions import load_safe_region
from pnac_ros.sims import arm, make_env
from pnac_ros.sims.arm import ARM, ARM_TASK, FESArmEnv, GAIN_NAMES, mass_matrix
from pnac_ros.sims.muscles import (force_length, force_velocity, MuscleModel, MuscleParams,
                                   MUSCLES, passive_force, SHOULDER_MUSCLES)
import pybullet as p
import pytest

P = MuscleParams()
Q_REF = tuple(P.q_ref)


@pytest.fixture(scope='module')
def env():
    e = FESArmEnv()
    yield e
    e.close()


def rollout(env, theta, seed, noise_seed=None):
    """Run one PD episode; return (return, integrated squared angle error, peak load)."""
    K = np.asarray(theta, dtype=float).reshape(6, 4)
    rng = np.random.default_rng(noise_seed)
    obs, _ = env.reset(seed=seed)
    total = err = peak = 0.0
    for _ in range(ARM.steps):
        noise = ARM_TASK.sigma * rng.standard_normal(6) if noise_seed is not None else 0.0
        obs, r, term, trunc, info = env.step(K @ ARM_TASK.features(obs) + noise)
        total, peak = total + r, max(peak, info['humerus_load'])
        err += float(np.sum((obs[4:] - obs[:2]) ** 2)) * ARM.dt
    assert trunc and not term
    return total, err, peak


def test_torque_signs_follow_the_moment_arms():
    m = MuscleModel(0.01)
    for i, name in enumerate(MUSCLES):
        m.reset()
        u = np.zeros(6)
        u[i] = 0.5
        F, tau, _ = m.step(u, np.array(Q_REF + (0.0, 0.0)))
        assert F[i] > 0 and np.all(np.delete(F, i) < 1e-9)          # l = 1: no passive force
        tau[np.abs(tau) < 1e-9] = 0.0
        np.testing.assert_array_equal(np.sign(tau), np.sign(P.moment_arms[i]))
        assert (name in SHOULDER_MUSCLES) == (P.moment_arms[i][0] != 0)


@pytest.mark.parametrize('muscle, joint, sign', [
    ('delt_ant', 0, 1), ('delt_post', 0, -1), ('brachialis', 1, 1), ('tri_short', 1, -1),
    ('biceps', 1, 1), ('tri_long', 1, -1)])
def test_each_muscle_alone_moves_its_joint(env, muscle, joint, sign):
    u = np.zeros(6)
    u[MUSCLES.index(muscle)] = 0.3
    env.reset(options={'start': Q_REF, 'target': Q_REF})
    for _ in range(10):
        obs, *_ = env.step(u)
    assert sign * (obs[joint] - Q_REF[joint]) > 0.05


@pytest.mark.parametrize('biarticular, cancel, sign', [
    ('biceps', 'tri_short', 1), ('tri_long', 'brachialis', -1)])
def test_biarticulars_act_on_the_shoulder(env, biarticular, cancel, sign):
    # an elbow muscle cancels the biarticular's elbow torque, isolating its shoulder action
    i, j = MUSCLES.index(biarticular), MUSCLES.index(cancel)
    u = np.zeros(6)
    u[i] = 0.3
    u[j] = 0.3 * P.f_max[i] * P.moment_arms[i][1] / -(P.f_max[j] * P.moment_arms[j][1])
    env.reset(options={'start': Q_REF, 'target': Q_REF})
    for _ in range(10):
        obs, *_ = env.step(u)
    assert sign * (obs[0] - Q_REF[0]) > 0.02


def test_activation_rises_and_falls_with_the_time_constants():
    dt = 0.001
    m = MuscleModel(dt)
    x = np.array(Q_REF + (0.0, 0.0))
    for k in range(1, 61):
        m.step(np.ones(6), x)
        np.testing.assert_allclose(m.activation, 1 - math.exp(-k * dt / P.tau_act), rtol=1e-9)
    a0 = m.activation.copy()
    for k in range(1, 101):
        m.step(np.zeros(6), x)
    np.testing.assert_allclose(m.activation, a0 * math.exp(-0.1 / P.tau_deact), rtol=1e-9)


def test_force_length_velocity_and_passive_shapes():
    lengths = np.linspace(0.4, 1.6, 121)
    fl = force_length(lengths)
    assert lengths[np.argmax(fl)] == pytest.approx(1.0) and fl.max() == pytest.approx(1.0)
    np.testing.assert_allclose(fl, fl[::-1], atol=1e-12)              # symmetric Gaussian
    assert force_length(1 + math.sqrt(P.gamma)) == pytest.approx(math.exp(-1))
    assert np.all(passive_force(lengths[lengths <= 1]) == 0)
    assert passive_force(1 + P.e0) == pytest.approx(1.0)
    assert np.all(np.diff(passive_force(lengths[lengths > 1])) > 0)
    v = np.linspace(-1.2, 3.0, 421)
    fv = force_velocity(v)
    assert force_velocity(0.0) == pytest.approx(1.0) and np.all(fv[v <= -1] == 0)
    assert np.all(np.diff(fv[v >= -1]) > 0) and fv.max() < P.f_len
    assert force_velocity(1e6) == pytest.approx(P.f_len, rel=1e-4)
    h = 1e-7
    conc, ecc = (1 - force_velocity(-h)) / h, (force_velocity(h) - 1) / h
    assert conc == pytest.approx(1 + 1 / P.a_f, rel=1e-4)
    assert ecc / conc == pytest.approx(P.ecc_slope_ratio, rel=1e-4)


def test_damping_matrix_is_the_speed_derivative_of_the_torque():
    m = MuscleModel(0.01)
    x = np.array([0.6, 1.4, 0.7, -1.3])
    u = np.array([0.2, 0.5, 0.1, 0.9, 0.4, 0.3])
    m.reset(0.3)
    D = m.step(u, x)[2].reshape(2, 2)
    numeric = np.zeros((2, 2))
    for j in range(2):
        taus = []
        for s in (1, -1):
            m.reset(0.3)
            taus.append(m.step(u, x + s * 1e-6 * np.eye(4)[2 + j])[1])
        numeric[:, j] = (taus[0] - taus[1]) / 2e-6
    np.testing.assert_allclose(D, numeric, rtol=1e-5)
    assert np.all(np.linalg.eigvalsh((D + D.T) / 2) <= 0)


def test_mass_matrix_matches_pybullet(env):
    for phi2 in (0.0, 0.7, 2.0):
        M = p.calculateMassMatrix(env._body, [0.3, phi2], physicsClientId=env._client)
        m11, m12, m22 = mass_matrix(phi2)
        np.testing.assert_allclose(M, [[m11, m12], [m12, m22]], rtol=1e-9)


def test_reward_penalises_error_and_stimulation(env):
    def first_reward(target, u):
        env.reset(options={'start': Q_REF, 'target': target})
        obs, r, _, _, info = env.step(u)
        e, u = obs[4:] - obs[:2], info['stimulation']
        assert r == pytest.approx(-ARM.dt * (ARM.w_error * e @ e + ARM.w_stim * u @ u))
        return r
    at_rest = first_reward(Q_REF, np.zeros(6))
    assert at_rest == pytest.approx(0.0, abs=1e-12)
    assert first_reward(Q_REF, np.full(6, 0.5)) < at_rest
    assert first_reward((Q_REF[0] + 0.2, Q_REF[1]), np.zeros(6)) < at_rest


def test_strong_co_contraction_is_stable(env):
    rng = np.random.default_rng(0)
    for i, u in enumerate([np.ones(6)] + [rng.uniform(0.5, 1.0, 6) for _ in range(30)]):
        env.reset(seed=i)
        speeds = np.array([env.step(u)[0][2:4] for _ in range(ARM.steps)])
        assert np.all(np.isfinite(speeds)) and np.abs(speeds[-1]).max() < 1.0     # settled
        assert np.abs(np.diff(speeds[-50:], axis=0)).max() < 0.5                 # no chatter
    obs, r, term, trunc, info = env.step(np.ones(6))
    assert info['humerus_load'] == pytest.approx(
        sum(info['muscle_forces'][MUSCLES.index(m)] for m in SHOULDER_MUSCLES))


def test_same_seed_same_returns_and_envs_are_independent():
    theta = load_safe_region(ARM_TASK.safe_region_file)[1]
    a, b = FESArmEnv(), FESArmEnv()
    try:
        ra = [rollout(a, theta, seed, noise_seed=seed) for seed in (5, 6)]
        rb = [rollout(b, theta, seed, noise_seed=seed) for seed in (5, 6)]
        assert ra == rb
        assert rollout(a, theta, 7, noise_seed=7) != ra[0]
        obs_a, _ = a.reset(seed=11)
        obs_b, _ = b.reset(seed=11)
        for k in range(20):                         # interleaved stepping in one process
            oa = a.step(np.full(6, 0.2))[0]
            ob = b.step(np.full(6, 0.2))[0]
        np.testing.assert_array_equal(oa, ob)
    finally:
        a.close()
        b.close()


def test_gymnasium_registration_and_checker():
    arm.register()
    arm.register()                                   # harmless twice
    env = gymnasium.make(arm.ENV_ID)
    try:
        check_env(env.unwrapped, skip_render_check=True)
        obs, _ = env.reset(seed=0)
        assert env.observation_space.contains(obs) and obs.shape == (6,)
    finally:
        env.close()


def test_actions_outside_the_unit_box_are_clipped(env):
    raw = np.array([-1.0, 2.0, 0.3, 5.0, -0.2, 0.7])
    env.reset(seed=9)
    obs_raw, r_raw, _, _, info = env.step(raw)
    np.testing.assert_array_equal(info['stimulation'], np.clip(raw, 0, 1))
    env.reset(seed=9)
    obs_clip, r_clip, *_ = env.step(np.clip(raw, 0, 1))
    np.testing.assert_array_equal(obs_raw, obs_clip)
    assert r_raw == r_clip


def test_episode_is_two_seconds_and_task_spec_is_consistent(env):
    obs, _ = env.reset(seed=1)
    assert np.all(obs[2:4] == 0)
    lo, hi = np.array(ARM.start_low), np.array(ARM.start_high)
    assert np.all((lo <= obs[:2]) & (obs[:2] <= hi) & (lo <= obs[4:]) & (obs[4:] <= hi))
    flags = [env.step(np.zeros(6))[2:4] for _ in range(ARM.steps)]
    assert ARM.steps == 200 and flags[-1] == (False, True) and not any(map(any, flags[:-1]))
    assert ARM_TASK.n_actions * ARM_TASK.n_features == len(GAIN_NAMES) == 24
    assert GAIN_NAMES[:4] == ['kp_delt_ant_shoulder', 'kp_delt_ant_elbow',
                              'kd_delt_ant_shoulder', 'kd_delt_ant_elbow']
    s = np.array([0.5, 1.0, 0.3, -0.4, 0.9, 0.8])
    np.testing.assert_allclose(ARM_TASK.features(s), [0.4, -0.2, -0.3, 0.4])
    assert ARM_TASK.baseline_features(s).shape == (ARM_TASK.n_baseline,)
    made = make_env(ARM_TASK)          # the spec names this simulator (lazily imported)
    try:
        assert isinstance(made, FESArmEnv) and ARM_TASK.env_id == arm.ENV_ID
        assert ARM_TASK.dt == ARM.dt
    finally:
        made.close()


def test_safe_region_file_loads_with_l1_rows_and_initial_gains_inside():
    region, theta0 = load_safe_region(ARM_TASK.safe_region_file)
    assert region.gain_names == GAIN_NAMES and region.contains(theta0)
    for m in SHOULDER_MUSCLES:
        for joint in ('shoulder', 'elbow'):
            labels = [lb for lb in region.row_labels
                      if lb.startswith(f'|kp_{m}_{joint}| + |kd_{m}_{joint}|')]
            assert len(labels) == 4
    K = theta0.reshape(6, 4)                 # flexors on +error, extensors on -error
    flexor = np.array([P.moment_arms[i][0] + P.moment_arms[i][1] > 0 for i in range(6)])
    assert np.all(K[flexor] >= 0) and np.all(K[~flexor] <= 0)


def test_initial_gains_reduce_the_error_against_no_stimulation(env):
    theta0 = load_safe_region(ARM_TASK.safe_region_file)[1]
    pd = [rollout(env, theta0, seed) for seed in range(20, 26)]
    off = [rollout(env, np.zeros(24), seed) for seed in range(20, 26)]
    assert np.mean([x[1] for x in pd]) < 0.1 * np.mean([x[1] for x in off])
    assert np.mean([x[0] for x in pd]) > np.mean([x[0] for x in off])


# best gains of the finite-difference ascent recorded in config/arm_safe_region.yaml
INSIDE_BEST = [0.9277, -0.0334, 0.0723, 0.0183, -0.9058, -0.5526, -0.0942, -0.0474, -0.8625,
               1.8925, -0.0667, 0.0858, 0.625, -1.7948, 0.0706, -0.0766, 0.828, 0.5756, 0.074,
               0.0244, -0.8885, -0.5809, -0.1115, -0.0191]
FREE_BEST = [1.3345, -0.1162, 0.118, 0.0166, -1.5062, -0.187, -0.1429, -0.0356, -0.884, 1.808,
             -0.0657, 0.0715, 0.6495, -1.5499, 0.072, -0.0571, 0.8135, 1.0893, 0.0853, 0.0539,
             -1.2989, -1.5728, -0.1454, -0.1058]


def test_better_gains_lie_outside_the_region(env):
    region, theta0 = load_safe_region(ARM_TASK.safe_region_file)
    assert region.contains(INSIDE_BEST) and not region.contains(FREE_BEST)
    seeds = range(3000, 3008)                      # not used by the search
    inside = np.array([rollout(env, INSIDE_BEST, s)[0] for s in seeds])
    free = np.array([rollout(env, FREE_BEST, s)[0] for s in seeds])
    start = np.array([rollout(env, theta0, s)[0] for s in seeds])
    assert np.all(free > inside) and inside.mean() > start.mean()

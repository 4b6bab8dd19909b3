"""The uBot balancing simulator: physics signs, falls, disturbance, determinism, gym API."""

import gymnasium
from gymnasium.utils.env_checker import check_env
import numpy as np
from pnac_ros.config.regions import load_safe_region
from pnac_ros.sims import make_env
from pnac_ros.sims import ubot
from pnac_ros.sims.ubot import ENV_ID, UBOT, UBOT_TASK, UBotBalanceEnv
import pytest

CALM = {'pitch': 0.0, 'disturbance': False}


@pytest.fixture(scope='module')
def env():
    e = UBotBalanceEnv()
    yield e
    e.close()


def episode(env, kp, kd, seed, sigma=0.0, speed=0.0):
    """Run the Gaussian PD policy; return (observations, rewards, infos, terminated)."""
    noise = np.random.default_rng(seed).normal(0.0, sigma, UBOT.steps)
    obs, _ = env.reset(seed=seed, options={'speed': speed})
    trace, rewards, infos = [obs], [], []
    for k in range(UBOT.steps):
        e = UBOT_TASK.features(obs)
        obs, reward, term, trunc, info = env.step(np.array([kp * e[0] + kd * e[1] + noise[k]]))
        trace.append(obs), rewards.append(reward), infos.append(info)
        if term or trunc:
            return np.array(trace), np.array(rewards), infos, term
    raise AssertionError('the episode neither terminated nor truncated at 20 s')


def test_zero_torque_falls_with_the_penalty(env):
    obs, rewards, infos, terminated = episode(env, 0.0, 0.0, seed=1)
    assert terminated and infos[-1]['fell'] and not any(i['fell'] for i in infos[:-1])
    assert abs(obs[-1, 0]) > UBOT.fall_angle >= abs(obs[-2, 0])
    assert len(rewards) < 150                       # an unstable pole of ~8 rad/s: < 1.5 s
    assert rewards[-1] < -UBOT.fall_penalty
    assert np.all(rewards[:-1] <= 0) and np.all(rewards[:-1] > -0.1)


def test_positive_torque_drives_forward_and_pitches_back(env):
    obs, _ = env.reset(seed=0, options=dict(CALM, torque=5.0))
    obs, reward, _, _, info = env.step([0.0])
    assert obs[2] > 0 and obs[1] < 0                # axle speed forward, body pitching back
    assert info['torque'] == 5.0
    assert info['energy'] == pytest.approx((5.0 / UBOT.motor_constant) ** 2 * UBOT.dt)
    assert reward == pytest.approx(-UBOT.w_energy * info['energy']
                                   - UBOT.w_angle * info['angle_error'] * UBOT.dt)
    obs, _ = env.reset(seed=0, options=dict(CALM, torque=-5.0))
    obs = env.step([0.0])[0]
    assert obs[2] < 0 and obs[1] > 0


def test_leaning_forward_falls_forward_and_gravity_sign(env):
    obs, _ = env.reset(seed=0, options=dict(CALM, pitch=0.02))
    for _ in range(20):
        obs = env.step([0.0])[0]
    assert obs[0] > 0.02 and obs[1] > 0


def test_one_step_delay_and_clipping(env):
    env.reset(seed=0, options=CALM)
    assert env.step([100.0])[4]['torque'] == 0.0    # the first step applies the pending 0
    assert env.step([-3.0])[4]['torque'] == UBOT.torque_limit
    assert env.step([0.0])[4]['torque'] == -3.0
    with pytest.raises(ValueError):
        env.step([float('nan')])


def test_region_gains_hold_a_full_episode_under_the_disturbance(env):
    region, theta0 = load_safe_region(UBOT_TASK.safe_region_file)
    for i, (kp, kd) in enumerate([theta0, region.interior_point()]):
        obs, rewards, infos, terminated = episode(env, kp, kd, seed=10 + i,
                                                  sigma=UBOT_TASK.sigma)
        assert not terminated and len(rewards) == UBOT.steps
        assert not any(info['fell'] for info in infos)
        assert np.ptp(obs[:, 3]) > 1.0              # the arm did move: a real disturbance
        assert -5.0 < rewards.sum() < -0.5


def test_fall_penalty_dominates_every_non_fall_return():
    worst = UBOT.episode_time * (UBOT.w_energy * (UBOT.torque_limit / UBOT.motor_constant) ** 2
                                 + UBOT.w_angle * UBOT.fall_angle)
    assert UBOT.fall_penalty >= 2 * worst


def test_wheel_drift_does_not_change_the_pitch(env):
    a = episode(env, 100.0, 4.0, seed=3)
    b = episode(env, 100.0, 4.0, seed=3, speed=4.0)
    assert np.allclose(a[0][:, [0, 1, 3, 4]], b[0][:, [0, 1, 3, 4]], atol=1e-12, rtol=0)
    assert np.allclose(b[0][:, 2] - a[0][:, 2], 4.0)
    assert np.allclose(a[1], b[1], atol=1e-12, rtol=0)


def test_same_seed_same_episode_and_envs_are_independent(env):
    other = UBotBalanceEnv()
    try:
        first = episode(env, 60.0, 3.0, seed=5, sigma=1.0)
        other.reset(seed=99)
        for _ in range(50):                          # another client stepping in between
            other.step([1.0])
        second = episode(env, 60.0, 3.0, seed=5, sigma=1.0)
        third = episode(other, 60.0, 3.0, seed=5, sigma=1.0)
    finally:
        other.close()
    for run in (second, third):
        assert np.array_equal(first[0], run[0]) and np.array_equal(first[1], run[1])
    assert not np.array_equal(first[0][:100], episode(env, 60.0, 3.0, seed=6)[0][:100])


def test_task_spec_features():
    obs = np.array([0.1, -0.5, 2.0, 0.3, 0.0, 0.25])
    assert np.array_equal(UBOT_TASK.features(obs), [0.1, -0.5])
    phi = UBOT_TASK.baseline_features(obs)
    assert phi.shape == (UBOT_TASK.n_baseline,) and phi[0] == 1.0 and phi[-1] == 0.75
    assert UBOT_TASK.gain_names == ['kp', 'kd'] and UBOT_TASK.n_actions == 1
    assert 0 < UBOT_TASK.sigma < 0.1 * UBOT.torque_limit


# The checker's advice on unnormalised or unbounded Boxes does not apply to SI units.
@pytest.mark.filterwarnings('ignore:.*(normalized|infinity):UserWarning')
def test_gymnasium_registration_make_and_checker():
    ubot.register()
    ubot.register()                                 # harmless when repeated
    made = gymnasium.make(ENV_ID)
    try:
        obs, _ = made.reset(seed=0)
        assert made.observation_space.contains(obs)
        for _ in range(200):
            obs, _, term, trunc, _ = made.step(made.action_space.sample())
            assert made.observation_space.contains(obs)
            if term or trunc:
                break
        check_env(made.unwrapped, skip_render_check=True)
    finally:
        made.close()
        made.close()                                # idempotent


def test_the_spec_matches_the_simulator():
    from pnac_ros.sims.ubot import ENV_ID
    assert UBOT_TASK.dt == UBOT.dt and UBOT_TASK.env_id == ENV_ID
    env = make_env(UBOT_TASK)
    try:
        assert isinstance(env, UBotBalanceEnv)
    finally:
        env.close()

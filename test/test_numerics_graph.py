"""The learner node under poisoned transitions: rejected, reported WARN then ERROR, learns on."""

from graph_helpers import CONFIG, GraphContext, learner_bench
import numpy as np
from pnac_ros.config.tasks import get_task
from pnac_ros.sims import make_env
import pytest
from test_claims_graph import _fields, _synthetic_episode

pytestmark = pytest.mark.timeout(90)


def _learner_statuses(probe):
    return [(level, message, values) for name, level, message, values in probe.diagnostics
            if name == 'pnac_ros/learner']


def test_poisoned_steps_are_rejected_reported_and_learning_goes_on(ros_domain):
    spec = get_task('ubot')
    env = make_env(spec)
    n_obs = env.observation_space.shape[0]
    env.close()
    rng = np.random.default_rng(3)
    poisoned = _synthetic_episode(rng, 0, 60, spec.n_actions, n_obs)
    # One finite but absurd reward, then six poisoned states in a row (5 make ERROR).
    e, t, r, flags, a, obs = poisoned[10]
    poisoned[10] = (e, t, 1e300, flags, a, obs)
    for k in range(20, 26):
        e, t, r, flags, a, obs = poisoned[k]
        poisoned[k] = (e, t, r, flags, a, np.where(np.arange(n_obs) == 0, 1e200, obs))
    clean = _synthetic_episode(rng, 1, 60, spec.n_actions, n_obs)
    with GraphContext(ros_domain, CONFIG / 'ubot.yaml') as context:
        bench = learner_bench(context, spec.n_actions, n_obs,
                              diagnostics_period=60.0)      # only the reports on change
        learner, probe, player, spinner = bench.learner, bench.probe, bench.player, bench.spinner
        steps = player.pub

        try:
            spinner.wait_for(lambda: _fields(probe.gains, episode=0), 20, 'the initial gains')
            spinner.wait_for(lambda: steps.get_subscription_count() >= 3, 10,
                             'the learner, controller and probe to read /pnac/step')
            player.play(poisoned)
            spinner.wait_for(lambda: _fields(probe.gains, episode=1), 15,
                             'the gains after the poisoned episode')
            numerics = learner.agent.numerics
            # Rejected at the door: the absurd reward's transition and the 1e200 states'.
            assert numerics.rejected_transitions >= 7 and numerics.rejected_updates == 0
            spinner.wait_for(lambda: any(lv == 'ERROR' for lv, _, _ in
                                         _learner_statuses(probe)), 10, 'an ERROR report')
            levels = [lv for lv, _, _ in _learner_statuses(probe)]
            assert levels.index('WARN') < levels.index('ERROR')
            error = next(v for lv, _, v in _learner_statuses(probe) if lv == 'ERROR')
            assert int(error['consecutive rejections']) >= 5
            assert int(error['rejected transitions']) >= 5
            assert learner.aborted == 0 and learner.agent.episode == 1
            theta1 = _fields(probe.gains, episode=1)[0]
            assert np.all(np.isfinite(theta1))
            player.play(clean)
            spinner.wait_for(lambda: _fields(probe.gains, episode=2), 15,
                             'the gains after the clean episode')
        finally:
            spinner.close()
    assert learner.agent.episode == 2 and numerics.level == 'OK'
    theta2 = np.array(_fields(probe.gains, episode=2)[0])
    assert np.all(np.isfinite(theta2)) and learner.region.contains(theta2)
    assert theta2.tolist() != theta1         # it learned from the clean episode

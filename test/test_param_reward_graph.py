"""The param_tuner with a task's reward topic, against a stand-in controller in this process."""

from graph_helpers import CONFIG
from jtc_double import ControllerDouble, INITIAL, NAMES, tuner_run
import pytest

pytestmark = pytest.mark.timeout(240)

TASK = CONFIG / 'two_joint_jtc_task.yaml'


@pytest.mark.parametrize('reward, error', [
    (-0.25, None),
    (None, 'no reward on /test/reward while the tracking window ran'),
    (float('nan'), 'a non-finite reward on /test/reward: nan'),
])
def test_a_reward_topic_gives_the_returns_and_a_silent_one_ends_the_run(
        ros_context, tmp_path, reward, error):
    task = tmp_path / 'reward_task.yaml'
    text = TASK.read_text()
    cost = '  reward:\n    cost: {position_error: 1.0, velocity: 0.01, effort: 0.0001}\n'
    assert cost in text
    task.write_text(text.replace(cost, '  reward: {topic: /test/reward}\n').replace(
        'safe_region: two_joint_safe_region.yaml',
        f'safe_region: {CONFIG / "two_joint_safe_region.yaml"}'))
    double = ControllerDouble(ros_context, 'plain', reward)
    with tuner_run(ros_context, double, task_file=str(task), episodes=3,
                   certify_pairs=1) as tuner:
        held = [double.get_parameter(n).value for n in NAMES]
    if error is None:       # the mean reward of the window times its 150 steps
        assert tuner.exit_code is None, tuner.record['error']
        assert tuner.record['returns'] == [-0.25 * 150] * 3
        assert tuner.record['status'] == 'completed'
    else:       # the first episode gives no return: the run ends, nothing is told
        assert tuner.exit_code == 1 and error in tuner.record['error']
        assert tuner.record['returns'] == [] and held == INITIAL
        assert tuner.record['restored']

"""A joint task whose rewards come from a user's node on a std_msgs/Float64 topic."""

from graph_helpers import CONFIG, graph_nodes, GraphContext, Spinner
import numpy as np
from pnac_ros.config.params import load_parameters
from pnac_ros.config.regions import config_path, ConfigError
from pnac_ros.config.task_file import parse_task
from pnac_ros.experiment.run import runner
from pnac_ros.wire import messages, qos
import pytest
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
import yaml

TARGET = np.array([0.5, -0.4])
PENALTY = 20.0          # two_joint_task.yaml's termination penalty (kept with the topic)


def reward_task(tmp_path):
    """Write the two-joint task with its cost replaced by a reward topic; return its path."""
    data = yaml.safe_load(config_path('two_joint_task.yaml').read_text())
    del data['task']['reward']['cost']
    data['task']['reward']['topic'] = '/my_robot/reward'
    path = tmp_path / 'reward_topic.yaml'
    path.write_text(yaml.safe_dump(data))
    return path


def user_reward(q):
    """Return the user's reward of a state: minus the squared distance to TARGET."""
    e = np.asarray(q, dtype=float) - TARGET
    return -float(e @ e)


class RewardNode(Node):
    """A user's reward node: one Float64 per /joint_states message, in order."""

    def __init__(self, **kwargs):
        super().__init__('my_reward', **kwargs)
        self.pub, self.sent = None, 0
        self.create_subscription(JointState, '/joint_states', self._on_state, qos.STATE)

    def start(self):
        self.pub = self.create_publisher(Float64, '/my_robot/reward', qos.COMMAND)

    def _on_state(self, msg):
        if self.pub is not None:
            self.pub.publish(Float64(data=user_reward(msg.position)))
            self.sent += 1


@pytest.mark.timeout(120)
def test_the_rewards_of_a_users_node_reach_the_learner_paired_with_their_states(
        ros_domain, tmp_path):
    task_file = reward_task(tmp_path)
    common = {'task': 'file', 'task_file': str(task_file)}
    overrides = {'simulator': dict(common, episodes=4,
                                   wait_for_nodes=['controller', 'learner', 'probe']),
                 'controller': common, 'learner': dict(common, critic='npg', gamma=0.99,
                                                       update_episodes=1, actor_alpha=1.0,
                                                       actor_alpha_tau=0.0,
                                                       significance=0.0)}
    records, decoder = [], messages.StepDecoder()
    with GraphContext(ros_domain, CONFIG / 'joint.yaml') as context:
        nodes = graph_nodes(context, overrides)
        probe, sim = nodes[0], nodes[-1]
        probe.create_subscription(JointState, 'pnac/step',
                                  lambda m: records.append(decoder.decode(m)), qos.STEP)
        rewards = RewardNode(context=context)
        spinner = Spinner(context, nodes + [rewards])
        try:
            spinner.wait_for(lambda: any('/my_robot/reward' in m for m in sim._missing()), 20,
                             'the simulator to wait for a reward publisher')
            assert records == [] and sim.phase == 'starting'
            rewards.start()
            spinner.wait_for(lambda: sim.exit_code is not None, 90, 'the simulator')
            spinner.wait_for(lambda: len(probe.by_episode(probe.gains)) > 4, 10,
                             'the gains after the last episode')
        finally:
            spinner.close()
    assert sim.exit_code == 0 and len(sim.returns) == 4
    stepped = [r for r in records if r.has_action]
    assert len(stepped) == 4 * 150 and rewards.sent == len(records)
    for r in stepped:                       # each reward is its own state's, exactly
        assert r.reward == user_reward(r.obs[:2]) - (PENALTY if r.terminated else 0.0)
    for k in range(4):
        assert sim.returns[k] == pytest.approx(sum(r.reward for r in stepped
                                                   if r.episode == k), abs=1e-9)
    gains = probe.by_episode(probe.gains)
    assert gains[-1] != gains[0]            # the learner learned from those rewards


def test_a_reward_topic_is_declared_alone_and_needs_the_graph(tmp_path, capsys):
    data = yaml.safe_load(config_path('two_joint_task.yaml').read_text())
    data['task']['reward']['topic'] = '/my_robot/reward'
    with pytest.raises(ConfigError, match=r'my\.yaml: task\.reward: give cost or topic'):
        parse_task(data, 'my.yaml')
    task_file = reward_task(tmp_path)
    overrides = {'task': 'file', 'task_file': str(task_file)}
    for algorithm in ('pnac', 'pnac-ps'):
        params = load_parameters(CONFIG / 'joint.yaml',
                                 overrides=dict(overrides, algorithm=algorithm))
        with pytest.raises(ValueError, match=r'task\.reward\.topic: the rewards of '
                                             r'two_joint come from /my_robot/reward'):
            runner(params)(params, 0, 1)
    from pnac_ros.cli import main
    assert main(['experiment', '--task-file', str(task_file), '--trials', '1',
                 '--episodes', '1', '--out', str(tmp_path / 'out')]) == 1
    err = capsys.readouterr().err
    assert 'task.reward.topic' in err and 'Traceback' not in err
    assert not (tmp_path / 'out').exists()      # refused before anything is written

"""
The whole loop under the run's key: forged commands, states and answers change nothing.

An outside node on the domain answers every /pnac/step it hears with a full-effort command
tagged for that very state, republishes the state with the reward set to -100, and sends
an applied-gains answer tagged ``episode=1000000000`` (which once switched off the
simulator's lock-step waits). With authentication on, the run's returns and gains must be
those of a clean run to the last digit, every forged message refused and counted.
"""

import json
import os

from graph_helpers import CONFIG, Spinner
from pnac_ros.wire import messages, qos
from processes import Bringup
import pytest
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

pytestmark = pytest.mark.timeout(300)

EPISODES = 3


class Attacker(Node):
    """Forge a command, a state and an answer for every state heard (module docstring)."""

    def __init__(self, **kwargs):
        super().__init__('attacker', **kwargs)
        self.sent = {'command': 0, 'step': 0, 'applied': 0}
        self.command = self.create_publisher(Float64MultiArray, 'pnac/command', qos.COMMAND)
        self.step = self.create_publisher(JointState, 'pnac/step', qos.STEP)
        self.applied = self.create_publisher(Float64MultiArray, 'pnac/applied_gains',
                                             qos.LATCHED)
        self.create_subscription(JointState, 'pnac/step', self._on_step, qos.STEP)

    def _on_step(self, msg):
        if msg.header.frame_id == 'forged':
            return                          # its own
        episode, step = int(msg.position[0]), int(msg.position[1])
        self.command.publish(messages.array_message(
            [20.0], messages.tag('command', episode=episode, step=step)))
        self.sent['command'] += 1
        forged = JointState(name=list(msg.name), position=list(msg.position))
        forged.header.stamp, forged.header.frame_id = msg.header.stamp, 'forged'
        forged.position[2] = -100.0
        self.step.publish(forged)
        self.sent['step'] += 1
        if step == 0:
            self.applied.publish(messages.array_message(
                [35.0, 6.0], messages.tag('applied', episode=1_000_000_000)))
            self.sent['applied'] += 1


def _run(tmp, name, attack):
    import rclpy
    from rclpy.context import Context
    from conftest import _DomainSelector
    from domain_coordinator import domain_id
    with domain_id(_DomainSelector()) as domain:
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_LOG_DIR=str(tmp / 'logs'),
                   ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', PYTHONUNBUFFERED='1')
        context = spinner = attacker = run = None
        if attack:
            context = Context()
            rclpy.init(args=[], context=context, domain_id=domain)
            attacker = Attacker(context=context)
            spinner = Spinner(context, [attacker])
        try:
            run = Bringup(['--task', 'ubot', '--episodes', str(EPISODES), '--params',
                           str(CONFIG / 'ubot.yaml'), '--out', str(tmp / name)], env)
            code = run.wait(240)
        finally:
            if spinner is not None:
                spinner.close()
                rclpy.try_shutdown(context=context)
            if run is not None:
                run.end()          # bringup and the nodes it started that still run
    summary = json.loads((tmp / name / 'summary.json').read_text())
    return code, summary, run.lines, attacker.sent if attacker else None


@pytest.fixture(scope='module')
def runs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp('loop_auth')
    return {'clean': _run(tmp, 'clean', False), 'attacked': _run(tmp, 'attacked', True),
            'logs': tmp / 'logs'}


def test_forged_commands_states_and_answers_change_nothing(runs):
    code, clean, lines, _ = runs['clean']
    assert code == 0, '\n'.join(lines)
    code, attacked, lines, sent = runs['attacked']
    assert code == 0, '\n'.join(lines)
    assert sent['command'] >= 1000 and sent['step'] >= 1000 and sent['applied'] >= 1, sent
    assert attacked['returns'] == clean['returns']          # to the last digit
    assert attacked['final_gains'] == clean['final_gains']
    assert attacked['published_gains'] == clean['published_gains']
    assert attacked['record_check']['passed']
    # bringup's own monitor refused the forged states and the answer
    foreign = attacked['foreign_loop_messages']
    assert foreign['/pnac/step'] >= sent['step'] // 2 and foreign['/pnac/applied_gains'] >= 1
    assert clean['foreign_loop_messages'] == {}


def test_the_forged_messages_are_counted_by_the_nodes_they_were_sent_to(runs):
    _, attacked, _, sent = runs['attacked']
    # The nodes' last diagnostics (summary.json): each counted what it refused, by topic.
    by_node = attacked['foreign_messages_by_node']
    assert by_node['simulator']['foreign on /pnac/command'] >= sent['command'] // 2
    assert by_node['simulator']['foreign on /pnac/applied_gains'] >= 1
    assert by_node['controller']['foreign on /pnac/step'] >= sent['step'] // 2
    assert by_node['learner']['foreign on /pnac/step'] >= sent['step'] // 2
    assert by_node['controller']['foreign gain messages'] == 0
    clean = runs['clean'][1]['foreign_messages_by_node']
    assert all(n == 0 for counts in clean.values() for n in counts.values()), clean
    # and logged the refusals (at most once a second per topic)
    logs = '\n'.join(p.read_text(errors='replace') for p in
                     (runs['logs']).rglob('*') if p.is_file())
    assert 'foreign message on /pnac/step ignored' in logs

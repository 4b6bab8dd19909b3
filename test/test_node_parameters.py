"""Node parameters: descriptors from the one table, errors at startup, checks at runtime."""

import subprocess
import sys

from graph_helpers import CONFIG, GraphContext, Spinner
from pnac_ros.config.params import PARAMETERS
from pnac_ros.config.regions import ConfigError
from pnac_ros.nodes.controller import ControllerNode
from pnac_ros.nodes.learner import LearnerNode
from pnac_ros.nodes.parameters import NODE_PARAMETERS, RUNTIME
from pnac_ros.nodes.simulator import SimulatorNode
from pnac_ros.wire import qos
import pytest
from rcl_interfaces.msg import ParameterEvent
from rcl_interfaces.srv import SetParameters
from rclpy.node import Node
from rclpy.parameter import Parameter


def node_run(role, ros_args, env, timeout=60):
    cmd = [sys.executable, '-m', f'pnac_ros.nodes.{role}', '--ros-args'] + ros_args
    return subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=timeout)


@pytest.mark.timeout(120)
@pytest.mark.parametrize('role, args, names', [
    ('learner', ['-p', 'actor_alpha:=-1.0'], ['actor_alpha', 'out of range']),
    ('controller', ['-p', 'sigma:=1'], ['sigma', 'double']),
    ('simulator', ['-p', 'task:=cartpole'], ['task', 'must be one of']),
])
def test_bad_value_at_startup_names_the_parameter_and_exits_non_zero(ros_env, role, args,
                                                                     names):
    done = node_run(role, args, ros_env)
    assert done.returncode == 2, done.stderr
    line = [x for x in done.stderr.splitlines() if 'error' in x]
    assert line and all(n in line[-1] for n in names), done.stderr


@pytest.mark.timeout(60)
def test_typo_in_a_parameter_file_is_an_error(ros_env, tmp_path):
    path = tmp_path / 'p.yaml'
    path.write_text((CONFIG / 'ubot.yaml').read_text().replace('actor_alpha:', 'actor_alfa:'))
    done = node_run('learner', ['--params-file', str(path)], ros_env)
    assert done.returncode == 2
    assert 'actor_alfa: unknown parameter' in done.stderr


@pytest.mark.parametrize('cls, values, match', [
    (LearnerNode, {'algorithm': 'ppo'}, r'learner: algorithm: must be one of'),
    (LearnerNode, {'gamma': 1.5}, r'gamma.*out of range'),
    (ControllerNode, {'seed': -1}, r'seed.*out of range'),
    (ControllerNode, {'safe_command': [25.0]},
     r'safe_command \[25.0\] is outside the task ubot action limits \[-20.0\] .. \[20.0\]'),
    (SimulatorNode, {'wait_for_nodes': ['controller', '']}, r'wait_for_nodes'),
    (SimulatorNode, {'step_timeout': float('nan')}, r'step_timeout'),
])
def test_bad_value_at_construction_raises_config_error(ros_context, cls, values, match):
    with pytest.raises(ConfigError, match=match):
        cls(context=ros_context, parameter_overrides=[Parameter(k, value=v)
                                                      for k, v in values.items()])


def test_descriptors_come_from_the_table(ros_context):
    node = ControllerNode(context=ros_context)
    try:
        for name in NODE_PARAMETERS['controller']:
            d = node.describe_parameter(name)
            assert d.description == PARAMETERS[name].description
            assert d.read_only == (name not in RUNTIME['controller'])
        sigma = node.describe_parameter('sigma')
        assert sigma.floating_point_range[0].from_value == PARAMETERS['sigma'].low
        assert node.describe_parameter('task').additional_constraints == \
            'one of: ubot, arm, panda, two_joint, file'
        assert node.describe_parameter('seed').integer_range[0].to_value == 2**31
    finally:
        node.destroy_node()


@pytest.mark.timeout(60)
def test_runtime_sets_are_checked_through_the_parameter_service(ros_domain):
    graph = GraphContext(ros_domain, CONFIG / 'ubot.yaml')
    learner = LearnerNode(context=graph.context)
    client_node = Node('operator', context=graph.context)
    client = client_node.create_client(SetParameters, 'learner/set_parameters')
    changes = []

    def on_event(msg):
        changes.extend(p.value.double_value for p in msg.changed_parameters
                       if msg.node == '/learner' and p.name == 'actor_alpha')
    client_node.create_subscription(ParameterEvent, '/parameter_events', on_event,
                                    qos.PARAMETER_EVENTS)
    spinner = Spinner(graph.context, [learner, client_node])
    try:
        spinner.wait_for(client.service_is_ready, 20.0, 'the parameter service')
        before = learner.get_parameter('actor_alpha').value

        def set_one(name, value):
            future = client.call_async(SetParameters.Request(
                parameters=[Parameter(name, value=value).to_parameter_msg()]))
            spinner.wait_for(future.done, 10.0, f'setting {name}')
            return future.result().results[0]

        for name, value, reason in [('actor_alpha', -1.0, 'out of range'),
                                    ('actor_alpha', float('inf'), 'out of range'),
                                    ('critic_alpha', 'big', 'type'),
                                    ('algorithm', 'nac', 'read-only'),
                                    ('gamma', 0.5, 'read-only')]:
            result = set_one(name, value)
            assert not result.successful and reason in result.reason, (name, result.reason)
        assert learner.get_parameter('actor_alpha').value == before     # unchanged
        # inside the table's range but far from the start value: refused while running
        for value in (before * 10.5, before / 101, 1e6):
            result = set_one('actor_alpha', value)
            assert not result.successful and 'while running: at most 10x' in result.reason
        assert learner.get_parameter('actor_alpha').value == before
        assert set_one('actor_alpha', before / 2).successful
        assert learner.p['actor_alpha'] == before / 2 and learner.step_sizes_changed
        assert learner.get_parameter('actor_alpha').type_ == Parameter.Type.DOUBLE
        # the bound is the start value's, not the last one's: 10x the start is the most
        assert set_one('actor_alpha', before * 10).successful
        assert not set_one('actor_alpha', before * 11).successful
        # every change is on /parameter_events (what the recorder records)
        spinner.wait_for(lambda: [v for v in changes if v == before * 10], 10.0,
                         'the change on /parameter_events')
        assert changes == [before / 2, before * 10]
    finally:
        spinner.close()
        graph.__exit__()


def test_node_help_lists_its_parameters(capsys):
    from pnac_ros.nodes.runner import run_node
    assert run_node(LearnerNode, ['learner', '--help']) == 0
    text = capsys.readouterr().out
    assert 'usage: learner' in text and '* actor_alpha' in text and 'algorithm' in text

"""Joint tasks from task files through the ROS graph: the Panda and a second URDF."""

import json
import shutil
import subprocess
import sys

from pnac_ros.cli import main
from pnac_ros.config.params import load_parameters
from pnac_ros.config.regions import config_path
from pnac_ros.experiment.trial import run_trial
from processes import Bringup
import pytest
import yaml

EPISODES = 3
FAST = {'algorithm': 'pnac', 'critic': 'npg', 'gamma': 0.99, 'update_episodes': 1,
        'actor_alpha': 1.0, 'actor_alpha_tau': 0.0,
        'significance': 0.0}    # action space, a step after every episode


def _params(path, base, **learner):
    data = yaml.safe_load(config_path(base).read_text())
    data['learner']['ros__parameters'].update(FAST, **learner)
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.mark.timeout(180)
def test_panda_lockstep_bringup_equals_the_in_process_run(ros_env, tmp_path, capsys):
    params = _params(tmp_path / 'panda.yaml', 'panda.yaml')
    run = Bringup(['--task', 'panda', '--episodes', str(EPISODES), '--params', str(params),
                   '--out', str(tmp_path / 'run')], ros_env)
    assert run.wait(150) == 0, '\n'.join(run.lines)
    record = run_trial(load_parameters(params), 0, EPISODES)
    assert [s for s in record['statuses'] if s in ('inside', 'projected')], 'no actor step'
    summary = json.loads((tmp_path / 'run' / 'summary.json').read_text())
    assert summary['published_gains'] == record['gains'] + [record['final_gains']]
    assert summary['returns'] == record['returns']
    assert summary['all_published_inside_region'] and summary['falls'] == 0
    bag = str(tmp_path / 'run' / 'run.mcap')
    run_dir = tmp_path / 'run'
    assert main(['audit', bag, '--json', '--key', str(run_dir / 'gains.key'), '--summary',
                 str(run_dir / 'summary.json')]) == 0
    audit = json.loads(capsys.readouterr().out)
    assert audit['passed'] and audit['safe'] and audit['record']['complete'], audit
    assert audit['checked_by_topic']['/pnac/gains'] == EPISODES + 1, audit
    assert main(['relearn', bag, '--json']) == 0
    result = json.loads(capsys.readouterr().out)
    assert result['equal'] and result['compared'] == EPISODES + 1


@pytest.mark.timeout(120)
def test_a_second_urdf_runs_from_its_task_file_alone(ros_env, tmp_path, capsys):
    """A user's task file outside the package (its region by name in config/)."""
    task_file = tmp_path / 'my_robot.yaml'
    shutil.copy(config_path('two_joint_task.yaml'), task_file)
    params = _params(tmp_path / 'joint.yaml', 'joint.yaml')
    run = Bringup(['--task-file', str(task_file), '--episodes', str(EPISODES), '--params',
                   str(params), '--single-process', '--out', str(tmp_path / 'run')], ros_env)
    assert run.wait(100) == 0, '\n'.join(run.lines)
    p = load_parameters(params, overrides={'task_file': str(task_file)})
    record = run_trial(p, 0, EPISODES)
    summary = json.loads((tmp_path / 'run' / 'summary.json').read_text())
    assert summary['published_gains'] == record['gains'] + [record['final_gains']]
    assert summary['returns'] == record['returns'] and len(record['returns']) == EPISODES
    assert summary['all_published_inside_region']
    task_file.unlink()          # the bag holds the task file: relearn needs no file of the run
    capsys.readouterr()
    assert main(['relearn', str(tmp_path / 'run' / 'run.mcap'), '--json']) == 0
    result = json.loads(capsys.readouterr().out)
    assert result['equal'] and result['compared'] == EPISODES + 1


CHECK = """
import pnac_ros.bags.audit, pnac_ros.nodes.controller, pnac_ros.nodes.learner
from pnac_ros.config.params import load_parameters
from pnac_ros.config.run_config import load_region
import sys
for task in ('ubot', 'arm', 'panda', 'two_joint'):
    spec, region, theta0 = load_region(load_parameters('joint.yaml', overrides={'task': task}))
    policy = spec.make_policy(1.0)
    assert policy.n_params == len(theta0) == region.n
loaded = sorted(m for m in sys.modules if m.startswith(('pybullet', 'pnac_ros.sims')))
print(loaded)
sys.exit(1 if loaded else 0)
"""


def test_learner_controller_and_audit_import_no_simulator():
    out = subprocess.run([sys.executable, '-c', CHECK], capture_output=True, text=True,
                         timeout=60)
    assert out.returncode == 0, out.stdout + out.stderr
    assert out.stdout.strip() == '[]'


@pytest.mark.timeout(120)
def test_the_simulator_tracks_a_reference_topic(ros_domain, tmp_path):
    from graph_helpers import CONFIG as _CONFIG, graph_nodes, GraphContext, Spinner
    from pnac_ros.wire import messages, qos
    from sensor_msgs.msg import JointState
    data = yaml.safe_load(config_path('two_joint_task.yaml').read_text())
    data['task']['reference'] = {'topic': '/pnac/reference',
                                 'initial': {'joint_1': 0.0, 'joint_2': 0.0},
                                 'max_step': {'joint_1': 0.54, 'joint_2': 0.44}}
    task_file = tmp_path / 'tracking.yaml'
    task_file.write_text(yaml.safe_dump(data))
    common = {'task': 'file', 'task_file': str(task_file)}
    overrides = {'simulator': dict(common, episodes=50,
                                   wait_for_nodes=['controller', 'learner', 'probe']),
                 'controller': common, 'learner': common}
    seen, decoder = [], messages.StepDecoder()
    with GraphContext(ros_domain, _CONFIG / 'joint.yaml') as context:
        nodes = graph_nodes(context, overrides)
        probe = nodes[0]
        probe.create_subscription(JointState, 'pnac/step', lambda m: seen.append(
            decoder.decode(m).obs[4:6].tolist()), qos.STEP)
        pub = probe.create_publisher(JointState, '/pnac/reference', qos.LATCHED)
        spinner = Spinner(context, nodes)
        try:
            spinner.wait_for(lambda: len(seen) > 10, 30, 'the first steps')
            assert seen[0] == [0.0, 0.0]
            pub.publish(JointState(name=['joint_2', 'joint_1', 'other'],
                                   position=[-0.3, 0.25, 9.0]))
            spinner.wait_for(lambda: seen[-1] == [0.25, -0.3], 20, 'the new set-point')
            n = len(seen)
            pub.publish(JointState(name=['joint_1'], position=[1.0]))     # joint_2 missing
            spinner.wait_for(lambda: len(seen) > n + 50, 20, 'more steps')
            assert seen[-1] == [0.25, -0.3]         # refused: the set-point stays
        finally:
            spinner.close()

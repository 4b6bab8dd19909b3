"""
The certified deployment through the ROS graph (pnac_ros.nodes.deployment).

The two-joint task (150 steps an episode) with certify_pairs 2 and noise-free tests: a
bringup run whose bag holds every test episode, its certificate and the deployed gains
(audited with the key and the summary), and whose noise-free episodes really ran the mean
action; and a respawned learner that rolls back to the deployed gains of its checkpoint.
"""

import json

from graph_helpers import CONFIG, graph_nodes, GraphContext, mean_action_residuals, Spinner
import numpy as np
from pnac_ros.bags.reader import read_bag
from pnac_ros.cli import main
from pnac_ros.config.params import load_parameters
from pnac_ros.config.regions import load_safe_region
from pnac_ros.config.tasks import task_spec
from pnac_ros.core.deployment import paired_bounds
from pnac_ros.nodes.deployment import plan_starts
from pnac_ros.wire import messages
from processes import Bringup
import pytest
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message
from std_msgs.msg import Float64MultiArray, String
from std_srvs.srv import Trigger
import yaml

TASK = str(CONFIG / 'two_joint_task.yaml')
EPISODES = 12               # train 3, test (4 episodes), train 1, test (4 episodes)
CERTIFY = {'certify_pairs': 2, 'certify_every': 3, 'certify_delta': 0.5,
           'certify_noise': False}
UBOT_EPISODES = 10          # train 6, then a test of 4 (certify_every 0)
UBOT = {'update_episodes': 1, 'actor_alpha': 1.0, 'actor_alpha_tau': 0.0, 'certify_pairs': 2,
        'certify_every': 0, 'certify_delta': 0.5}
FAST = {'algorithm': 'pnac', 'critic': 'npg', 'gamma': 0.99, 'update_episodes': 1,
        'actor_alpha': 1.0, 'actor_alpha_tau': 0.0,
        'significance': 0.0}    # action space, a step after every episode


def _params(path, seed=0, **learner):
    data = yaml.safe_load((CONFIG / 'joint.yaml').read_text())
    data['/**']['ros__parameters'].update(task_file=TASK, seed=seed)
    data['learner']['ros__parameters'].update({**FAST, **CERTIFY, **learner})
    path.write_text(yaml.safe_dump(data))
    return path


def _bag(path, topic, cls):
    return [deserialize_message(m.data, cls) for m in read_bag(path, topics=[topic]).messages]


@pytest.fixture(scope='module')
def deployed_run(tmp_path_factory):
    from conftest import _DomainSelector
    from domain_coordinator import domain_id
    import os
    tmp = tmp_path_factory.mktemp('deployment')
    params = _params(tmp / 'joint.yaml')
    with domain_id(_DomainSelector()) as domain:
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_LOG_DIR=str(tmp / 'logs'),
                   ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', PYTHONUNBUFFERED='1')
        with Bringup(['--task-file', TASK, '--episodes', str(EPISODES), '--params',
                      str(params), '--out', str(tmp / 'run')], env) as run:
            code = run.wait(200)
    assert code == 0, '\n'.join(run.lines)
    summary = json.loads((tmp / 'run' / 'summary.json').read_text())
    return tmp / 'run', params, summary, run.lines


@pytest.mark.timeout(260)
def test_the_tests_run_on_the_plant_and_their_certificates_hold_the_recorded_returns(
        deployed_run):
    out, _, s, _ = deployed_run
    starts = plan_starts(EPISODES, CERTIFY['certify_pairs'], CERTIFY['certify_every'])
    assert starts == [3, 8] and s['episodes'] == EPISODES       # every plant episode counts
    certs = s['deployments']
    assert [c['at_episode'] - 4 for c in certs] == starts and s['deployment_tests'] == 2
    tags = [messages.parse_label(t)[1] for t in s['published_gains_tags']]
    by_episode = {f['episode']: (f, v) for f, v in zip(tags, s['published_gains'])
                  if 'episode' in f}
    for cert, start in zip(certs, starts):
        # the certificate's returns are those of the plant episodes the graph ran
        assert cert['candidate_returns'] == [s['returns'][start], s['returns'][start + 2]]
        assert cert['deployed_returns'] == [s['returns'][start + 1], s['returns'][start + 3]]
        mean, _, lcb, ucb = paired_bounds(np.subtract(cert['candidate_returns'],
                                                      cert['deployed_returns']), cert['delta'])
        assert (cert['mean_difference'], cert['lower_bound'], cert['upper_bound']) == (
            mean, lcb, ucb)
        assert cert['deployed'] == (lcb > 0.0) and cert['delta'] == 0.5 / 2
        for k in range(4):      # interleaved candidate, deployed; tagged noise-free
            fields, values = by_episode[start + k]
            assert fields['certify'] == 1 and fields['noise'] == 0
            assert fields['candidate'] == int(k % 2 == 0) and fields['test'] == cert['test']
            assert values == (cert['candidate'] if k % 2 == 0 else cert['incumbent'])
    for k in set(range(EPISODES)) - {e for x in starts for e in range(x, x + 4)}:
        assert 'certify' not in by_episode[k][0]
    # (this run's candidates are refused: the deployed gains stay the initial ones; a
    # deployment is checked with the uBot below)
    expected = ([c for c in certs if c['deployed']] or [{'candidate': certs[0]['incumbent']}]
                )[-1]['candidate']
    assert s['deployed_gains'] == expected
    # The bag holds the deployed gains and the certificates, signed; the audit agrees.
    bag = str(out / 'run.mcap')
    deployments = _bag(bag, '/pnac/deployment', Float64MultiArray)
    assert list(deployments[-1].data) == expected
    labels = [messages.parse_tag(m) for m in deployments]
    assert [f.get('tests') for _, f in labels] == [0, 1, 2]
    assert all(' mac=' in m.layout.dim[0].label for m in deployments)
    texts = [json.loads(m.data) for m in _bag(bag, '/pnac/deployment_certificate', String)]
    assert [t['lower_bound'] for t in texts] == [c['lower_bound'] for c in certs]
    assert all('mac' in t for t in texts)


@pytest.mark.timeout(120)
def test_the_audit_checks_the_deployments(deployed_run, capsys, tmp_path):
    out, _, s, _ = deployed_run
    args = ['audit', str(out / 'run.mcap'), '--json', '--key', str(out / 'gains.key')]
    assert main(args + ['--summary', str(out / 'summary.json')]) == 0
    audit = json.loads(capsys.readouterr().out)
    d = audit['deployment']
    assert audit['passed'] and d['ok'] and d['certificates'] == 2 and d['messages'] == 3, d
    assert d['deployed_gains'] == s['deployed_gains'] and d['foreign'] == 0
    # A summary listing a certificate the bag lacks fails the audit.
    bad = dict(s, deployments=s['deployments'] + [dict(s['deployments'][0], seq=1)])
    (tmp_path / 'summary.json').write_text(json.dumps(bad))
    assert main(args + ['--summary', str(tmp_path / 'summary.json')]) == 1
    audit = json.loads(capsys.readouterr().out)
    assert audit['deployment']['missing_certificates'] == [
        {'test': s['deployments'][0]['test'], 'seq': 1}]


@pytest.mark.timeout(120)
def test_a_noise_free_test_episode_applies_the_mean_action(deployed_run):
    out, params, s, _ = deployed_run
    spec = task_spec(load_parameters(params))
    noise_free = {e for c in s['deployments']
                  for e in range(c['at_episode'] - 4, c['at_episode'])}
    gains = {}
    for label, values in zip(s['published_gains_tags'], s['published_gains']):
        fields = messages.parse_label(label)[1]
        if 'episode' in fields:
            gains[fields['episode']] = np.array(values)
    residual = {True: [], False: []}
    for e, values in mean_action_residuals(out / 'run.mcap', spec, gains).items():
        residual[e in noise_free] += values
    assert len(residual[True]) == 8 * 150 and len(residual[False]) == 4 * 150
    assert max(residual[True]) == 0.0           # K e exactly: no exploration draw
    assert min(residual[False]) > 0.0           # training episodes explore


@pytest.mark.timeout(240)
def test_a_respawned_learner_rolls_back_to_the_deployed_gains(ros_domain, tmp_path):
    """The uBot (it learns fast with these steps); its test runs with exploration noise."""
    _, theta0 = load_safe_region('ubot_safe_region.yaml')
    params = CONFIG / 'ubot.yaml'
    checkpoint = str(tmp_path / 'learner.npz')
    learner = dict(UBOT, checkpoint_file=checkpoint, episodes=UBOT_EPISODES)
    overrides = {'simulator': {'episodes': UBOT_EPISODES,
                               'wait_for_nodes': ['controller', 'learner', 'probe']},
                 'learner': learner}
    with GraphContext(ros_domain, params) as context:
        nodes = graph_nodes(context, overrides)
        spinner = Spinner(context, nodes)
        try:
            first = nodes[2]
            # the certificate is recorded after the rule counts the test (the spinner's
            # thread runs the callback while this one polls): wait for the record itself
            spinner.wait_for(lambda: len(first.deployment.certificates) == 1, 120, 'the test')
            cert = first.deployment.certificates[0]
            assert cert['deployed'], 'no deployment: the test checks too little'
            deployed = first.deployment.deployed
            assert deployed.tolist() == cert['candidate'] and not np.allclose(deployed, theta0)
        finally:
            spinner.close()
        # A new learner (as after a respawn) resumes from the checkpoint.
        from pnac_ros.nodes.controller import ControllerNode
        from pnac_ros.nodes.learner import LearnerNode
        from graph_helpers import Probe
        probe, controller = Probe(context=context), ControllerNode(context=context)
        second = LearnerNode(context=context, parameter_overrides=[
            Parameter(k, value=v) for k, v in dict(learner, start_timeout=2.0,
                                                   gains_readers=['controller']).items()])
        client = probe.create_client(Trigger, 'learner/rollback_best')
        spinner = Spinner(context, [probe, controller, second])
        try:
            spinner.wait_for(lambda: second.resumed and client.service_is_ready(),
                             30, 'the respawned learner')
            assert second.deployment.deployed.tolist() == deployed.tolist()
            assert second.deployment.rule.tests == 1
            future = client.call_async(Trigger.Request())
            spinner.wait_for(future.done, 10, 'the answer of rollback_best')
            assert future.result().success, future.result().message
            spinner.wait_for(lambda: [v for f, v in probe.gains if f.get('rollback')], 20,
                             'the rollback gains')
            assert [v for f, v in probe.gains if f.get('rollback')] == [deployed.tolist()]
            spinner.wait_for(lambda: controller.theta.tolist() == deployed.tolist(), 10,
                             'the controller applying the deployed gains')
        finally:
            spinner.close()

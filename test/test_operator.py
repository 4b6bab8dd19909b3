"""Operator commands on the learner: freeze, resume, roll back, through the controller's gate."""

from graph_helpers import CONFIG, graph_nodes, GraphContext, Spinner
import numpy as np
from pnac_ros.config.regions import load_safe_region
from pnac_ros.wire import qos
import pytest
from std_msgs.msg import String
from std_srvs.srv import Trigger

LEARNER = {'update_episodes': 1, 'actor_alpha': 1.0, 'actor_alpha_tau': 0.0}


def _call(spinner, client, what):
    spinner.wait_for(client.service_is_ready, 10, f'the service {what}')
    future = client.call_async(Trigger.Request())
    spinner.wait_for(future.done, 10, f'the answer of {what}')
    return future.result()


@pytest.mark.timeout(120)
@pytest.mark.parametrize('algorithm', ['pnac', 'pnac-ps'])
def test_rollback_freeze_and_resume_through_the_services(ros_domain, algorithm):
    # pnac-ps: its pairs are published, its frozen and rolled-back gains are exactly
    # the gains in effect and the deployed ones (not its search mean in the band)
    _, theta0 = load_safe_region('ubot_safe_region.yaml')
    overrides = {'simulator': {'episodes': 200,
                               'wait_for_nodes': ['controller', 'learner', 'probe']},
                 'learner': dict(LEARNER, algorithm=algorithm, episodes=200)}
    with GraphContext(ros_domain, CONFIG / 'ubot.yaml') as context:
        probe, controller, learner, sim = graph_nodes(context, overrides)
        events = []
        probe.create_subscription(String, 'pnac/operator', lambda m: events.append(m.data),
                                  qos.LATCHED_LOG)
        clients = {name: probe.create_client(Trigger, f'learner/{name}') for name in
                   ('freeze', 'resume', 'rollback_initial', 'rollback_best')}
        spinner = Spinner(context, [probe, controller, learner, sim])
        try:
            spinner.wait_for(lambda: len(probe.by_episode(probe.gains)) >= 4, 60,
                             'three learned gains')
            assert not np.allclose(probe.gains[-1][1], theta0)       # learning moved them
            answer = _call(spinner, clients['rollback_initial'], 'rollback_initial')
            assert answer.success and answer.message.startswith('rollback: initial gains')
            spinner.wait_for(lambda: [f for f, v in probe.gains if f.get('rollback')], 10,
                             'the rollback gains')
            fields, values = [(f, v) for f, v in probe.gains if f.get('rollback')][0]
            assert values == theta0.tolist()
            # The controller applied them through its gate (its answer carries their seq).
            spinner.wait_for(lambda: any(f.get('seq') == fields['seq'] for f, _ in
                                         probe.applied), 10, 'the applied rollback gains')
            assert [v for f, v in probe.applied if f.get('seq') == fields['seq']] == [
                theta0.tolist()]
            assert controller.theta.tolist() == theta0.tolist()
            # Frozen: the next episode ends are answered with the same gains.
            spinner.wait_for(lambda: len([f for f, _ in probe.gains if f.get('frozen')]) >= 2,
                             30, 'two frozen episodes')
            assert all(v == theta0.tolist() for f, v in probe.gains if f.get('frozen'))
            again = _call(spinner, clients['freeze'], 'freeze')
            assert not again.success and again.message == 'learning is already frozen'
            assert _call(spinner, clients['resume'], 'resume').success
            n = len(probe.gains)
            spinner.wait_for(lambda: any(not f.get('frozen') and 'episode' in f and
                                         v != theta0.tolist() for f, v in probe.gains[n:]),
                             30, 'learning again')
            # rollback_best: the deployed gains (no test has run yet: the initial gains)
            deployed = learner.deployment.deployed
            answer = _call(spinner, clients['rollback_best'], 'rollback_best')
            assert answer.success and answer.message.startswith('rollback: deployed gains')
            spinner.wait_for(lambda: len([f for f, v in probe.gains if f.get('rollback')]) == 2,
                             10, 'the second rollback')
            last = [v for f, v in probe.gains if f.get('rollback')][-1]
            assert last == deployed.tolist() == theta0.tolist()
            assert learner.region.contains(np.array(last))
            spinner.wait_for(lambda: len(events) == 4, 10, 'the operator events')
        finally:
            spinner.close()
    assert [e.split(':')[0] for e in events] == ['rollback', 'refused', 'resume', 'rollback']


@pytest.mark.timeout(120)
def test_with_a_key_only_signed_fresh_requests_reach_the_learner(ros_domain, tmp_path):
    """Services refused, a stranger's request ignored, `pnac operator` works, no replay."""
    import argparse
    import json
    import time
    from pnac_ros.cli import main
    from pnac_ros.config.command_line import CommandError
    from pnac_ros.live.operator_command import _run_settings
    from pnac_ros.wire import messages
    from pnac_ros.wire.gains_auth import create_key_file, GainsKey
    from pnac_ros.wire.operator_requests import MAX_AGE_NS
    from std_msgs.msg import Float64MultiArray
    path = create_key_file(tmp_path / 'gains.key')
    keyed = {'gains_key_file': str(path), 'run_id': 'operator-test'}
    overrides = {'simulator': dict(keyed, episodes=200,
                                   wait_for_nodes=['controller', 'learner', 'probe']),
                 'controller': keyed, 'learner': dict(LEARNER, **keyed)}
    with GraphContext(ros_domain, CONFIG / 'ubot.yaml') as context:
        probe, controller, learner, sim = graph_nodes(context, overrides)
        events, requests = [], []
        probe.create_subscription(String, 'pnac/operator', lambda m: events.append(m.data),
                                  qos.LATCHED_LOG)
        probe.create_subscription(Float64MultiArray, 'pnac/operator_request',
                                  requests.append, qos.REQUESTS)
        stranger = probe.create_publisher(Float64MultiArray, 'pnac/operator_request',
                                          qos.REQUESTS)
        freeze = probe.create_client(Trigger, 'learner/freeze')
        spinner = Spinner(context, [probe, controller, learner, sim])
        try:
            spinner.wait_for(lambda: len(probe.by_episode(probe.gains)) >= 2, 60,
                             'learned gains')
            answer = _call(spinner, freeze, 'freeze')
            assert not answer.success and 'pnac operator freeze --run' in answer.message
            key = learner.key                   # bound to the run (config.run_binding)
            assert 'run=operator-test ' in key.binding
            with pytest.raises(CommandError, match='--key needs the run'):
                _run_settings(argparse.Namespace(run_dir=None, key=str(path), binding=None))
            spinner.wait_for(lambda: stranger.get_subscription_count() >= 2, 10, 'matched')
            # the key's holder, but for another run (the binding of another run id)
            other = GainsKey.from_file(path).bound(key.binding.replace('operator-test', 'x'))
            for label in ('operator action=0 seq=1', 'operator action=0 seq=1 mac='
                          + 'ab' * 32, f'operator action=0 seq={time.time_ns()}',
                          other.sign(f'operator action=0 seq={time.time_ns()}', [])):
                stranger.publish(messages.array_message([], label))
            spinner.wait_for(lambda: learner.operator.foreign_requests == 4, 10,
                             "the stranger's requests")
            assert not learner.operator.frozen
            run = tmp_path / 'run'              # as bringup writes it (graph.summary)
            run.mkdir()
            (run / 'run.json').write_text(json.dumps(
                {'run_id': 'operator-test', 'binding': key.binding, 'gains_key': str(path)}))
            assert main(['operator', 'freeze', '--run', str(run), '--timeout', '20']) == 0
            assert learner.operator.frozen
            spinner.wait_for(lambda: len(requests) == 5, 10, 'the signed request')
            stranger.publish(requests[-1])                  # captured and replayed
            # a resume stamped beyond the allowed clock difference (newer than the last,
            # so refused for its time alone: taken, it would block every later request)
            future = time.time_ns() + MAX_AGE_NS + 10**9
            label = key.sign(f'operator action=1 seq={future}', [])
            stranger.publish(messages.array_message([], label))
            spinner.wait_for(lambda: learner.operator.foreign_requests == 6, 10,
                             'the replay and the stale request')
            assert learner.operator.frozen                      # neither resumed it
            by_hand = ['--key', str(path), '--binding', key.binding, '--timeout', '20']
            assert main(['operator', 'resume'] + by_hand) == 0
            assert not learner.operator.frozen
            assert main(['operator', 'resume'] + by_hand) == 1
            spinner.wait_for(lambda: sum('(request seq=' in e for e in events) == 5, 10,
                             'the five answers on /pnac/operator')
        finally:
            spinner.close()
    answered = [e for e in events if '(request seq=' in e]
    assert [e.split(':')[0] for e in answered] == ['freeze', 'refused', 'refused', 'resume',
                                                   'refused']
    assert 'replayed' in answered[1] and 'stale' in answered[2]
    assert 'learning is not frozen' in answered[4]

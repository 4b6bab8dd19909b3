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
def test_rollback_freeze_and_resume_through_the_services(ros_domain):
    _, theta0 = load_safe_region('ubot_safe_region.yaml')
    overrides = {'simulator': {'episodes': 200,
                               'wait_for_nodes': ['controller', 'learner', 'probe']},
                 'learner': LEARNER}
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

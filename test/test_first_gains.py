"""
A resumed learner's first gains wait for a state; the simulator sends one to a new reader.

The learner resumed from its checkpoint publishes its first gains only once a /pnac/step
message has reached it (its reader is then matched by the simulator's writer, and it gets
the next episode from its first state); at an episode boundary the simulator publishes the
final state again for every /pnac/step reader that matches (pnac_ros.nodes.first_gains).
"""

import time

from graph_helpers import CONFIG, GraphContext, learner_bench, plant_bench, Spinner
import numpy as np
from pnac_ros.config import checkpoint
from pnac_ros.config.params import agent_config, load_parameters
from pnac_ros.config.regions import load_safe_region
from pnac_ros.config.tasks import get_task
from pnac_ros.core import NACAgent
from pnac_ros.nodes.simulator import SimulatorNode
from pnac_ros.sims import make_env
from pnac_ros.wire import messages, qos
import pytest
from rclpy.node import Node
from sensor_msgs.msg import JointState
from test_claims_graph import _fields, _learn_explicitly, _synthetic_episode, WAITING


def _resumable(tmp_path):
    """Return (spec, n_obs, agent, checkpoint path, rng): a checkpoint after episode 0."""
    p, spec = load_parameters('ubot.yaml'), get_task('ubot')
    env = make_env(spec)
    n_obs = env.observation_space.shape[0]
    env.close()
    region, theta0 = load_safe_region('ubot_safe_region.yaml')
    agent = NACAgent(spec.make_policy(p['sigma']), theta0, spec.n_baseline, agent_config(p),
                     region.A, region.b)
    rng = np.random.default_rng(5)
    episode0 = _synthetic_episode(rng, 0, 30, spec.n_actions, n_obs)
    _learn_explicitly(agent, spec, episode0)
    path = tmp_path / 'learner_checkpoint.npz'
    checkpoint.save(path, agent, p, region, next_episode=1)
    return spec, n_obs, agent, path, rng, episode0


@pytest.mark.timeout(90)
def test_resumed_gains_wait_for_a_state_and_a_repeated_final_state_is_answered_once(
        ros_domain, tmp_path):
    spec, n_obs, agent, path, rng, episode0 = _resumable(tmp_path)
    saved = agent.theta.tolist()
    episode1 = _synthetic_episode(rng, 1, 30, spec.n_actions, n_obs)
    _learn_explicitly(agent, spec, episode1)        # what learning episode 1 gives
    episode2 = _synthetic_episode(rng, 2, 30, spec.n_actions, n_obs)
    with GraphContext(ros_domain, CONFIG / 'ubot.yaml') as context:
        bench = learner_bench(context, spec.n_actions, n_obs, checkpoint_file=str(path))
        learner, probe, player, spinner = bench.learner, bench.probe, bench.player, bench.spinner
        learner.first.RESUME_WAIT = 120.0       # the state, not the fallback, ends the wait
        try:
            spinner.wait_for(lambda: learner.agent is not None
                             and player.pub.get_subscription_count() >= 3
                             and learner.first.waiting_for(time.monotonic()) == [WAITING], 20,
                             'the resumed learner to wait for a state alone')
            assert learner.writer.published == 0 and probe.gains == []
            # the simulator at the boundary after episode 0: its final state, then again
            player.play([episode0[-1], episode0[-1]])
            spinner.wait_for(lambda: learner.repeated == 1, 15, 'the repeated state')
            spinner.wait_for(lambda: len(_fields(probe.gains, episode=1)) == 2, 15,
                             'the resumed gains and the answer to the final state')
            player.play(episode1)
            spinner.wait_for(lambda: _fields(probe.gains, episode=2), 15, 'the next gains')
            # frozen learning answers every final state: a repeated one once
            learner.operator.frozen = True
            player.play([episode2[-1]] * 2)
            spinner.wait_for(lambda: learner.repeated == 2, 15, 'the second repeat')
            spinner.wait_for(lambda: _fields(probe.gains, episode=3, frozen=1), 15,
                             'the frozen answer')
        finally:
            spinner.close()
    # the resumed gains first, then the answer to the final state (the learner had not
    # seen its episode begin: nothing learned), none to its repeat; then episode 1
    # learned from its start
    tags = [f for f, _ in probe.gains]
    assert [{k: v for k, v in f.items() if k != 'seq'} for f in tags[:2]] == [
        {'episode': 1, 'resumed': 1}, {'episode': 1}]
    assert _fields(probe.gains, episode=1) == [saved, saved]
    assert _fields(probe.gains, episode=2) == [agent.theta.tolist()]
    assert learner.stream.skipped_steps == 1 and learner.agent.episode == 2
    assert len(_fields(probe.gains, episode=3, frozen=1)) == 1 and len(probe.gains) == 4


@pytest.mark.timeout(60)
def test_resumed_gains_go_out_resume_wait_after_a_simulator_that_sends_no_state(
        ros_domain, tmp_path):
    spec, n_obs, agent, path, _, _ = _resumable(tmp_path)
    with GraphContext(ros_domain, CONFIG / 'ubot.yaml') as context:
        bench = learner_bench(context, spec.n_actions, n_obs, checkpoint_file=str(path))
        learner, probe, spinner = bench.learner, bench.probe, bench.spinner
        learner.first.RESUME_WAIT = 0.5
        try:
            spinner.wait_for(lambda: probe.gains, 20, 'the resumed gains')
            arrived = time.monotonic()          # a little after they came: a lower bound
        finally:
            spinner.close()
    assert learner.first.seen is not None and arrived - learner.first.seen >= 0.5
    assert _fields(probe.gains, episode=1, resumed=1) == [agent.theta.tolist()]
    assert learner.first.heard is False


class _StepReader(Node):
    """Decode every /pnac/step message it gets."""

    def __init__(self, n_actions, **kwargs):
        super().__init__('late_reader', **kwargs)
        self.decoder, self.records = messages.StepDecoder(n_actions), []
        self.create_subscription(JointState, 'pnac/step',
                                 lambda msg: self.records.append(self.decoder.decode(msg)),
                                 qos.STEP)


@pytest.mark.timeout(90)
def test_at_a_boundary_the_simulator_sends_its_final_state_to_a_reader_that_matches(
        ros_domain):
    _, theta0 = load_safe_region('ubot_safe_region.yaml')
    late = late_spinner = None
    with GraphContext(ros_domain, CONFIG / 'ubot.yaml') as context:
        bench = plant_bench(context, SimulatorNode, episodes=2, step_timeout=60.0)
        sim, gains, spinner = bench.sim, bench.gains, bench.spinner
        try:
            gains.publish(messages.array_message(theta0, 'gains episode=0'))
            spinner.wait_for(lambda: sim.phase == 'gains' and sim.episode == 1, 60,
                             'the end of episode 0')
            final, before = sim.t, sim.repeated
            late = _StepReader(get_task('ubot').n_actions, context=context)
            late_spinner = Spinner(context, [late])
            late_spinner.wait_for(lambda: late.records, 20, 'a state for the new reader')
            assert sim.phase == 'gains' and sim.episode == 1    # still at the boundary
        finally:
            spinner.close()
            if late_spinner is not None:
                late_spinner.close()
    rec = late.records[0]
    assert (rec.episode, rec.step, rec.final) == (0, final, True)
    assert sim.repeated == before + 1

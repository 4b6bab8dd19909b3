"""README claims of the real-time mode through ROS nodes: zero-order hold, clock_period."""

import time

from graph_helpers import CONFIG, graph_nodes, GraphContext, Spinner
import numpy as np
from pnac_ros.config.regions import ConfigError, load_safe_region
from pnac_ros.config.seeding import episode_seed
from pnac_ros.config.tasks import get_task
from pnac_ros.nodes.simulator import SimulatorNode
from pnac_ros.sims import make_env
from pnac_ros.wire import messages, qos
import pytest
from rclpy.parameter import Parameter
from std_msgs.msg import Float64MultiArray
from test_claims_graph import StepLog


# -- real time: zero-order hold; clock_period ----------------------------------------------

class TickedSimulator(SimulatorNode):
    """The simulator node, noting for each state it publishes whether a tick published it."""

    def __init__(self, **kwargs):
        self.in_tick, self.from_tick, self.published_at = False, [], []
        super().__init__(**kwargs)

    def _tick(self):
        self.in_tick = True
        try:
            super()._tick()
        finally:
            self.in_tick = False

    def _publish(self, obs, reward, flags, action):
        self.from_tick.append(self.in_tick)
        self.published_at.append(time.monotonic())
        super()._publish(obs, reward, flags, action)


@pytest.mark.timeout(60)
def test_real_time_holds_the_latest_command_over_the_ticks(ros_domain):
    spec = get_task('arm')
    c1, c2 = np.linspace(0.1, 0.6, 6), np.linspace(0.9, 0.4, 6)
    with GraphContext(ros_domain, CONFIG / 'arm.yaml') as context:
        sim = TickedSimulator(context=context, parameter_overrides=[
            Parameter('real_time', value=True), Parameter('episodes', value=1),
            Parameter('step_timeout', value=1.0),   # no applied gains come after the end
            Parameter('wait_for_nodes', value=['ctl'])])
        ctl = StepLog('ctl', spec.n_actions, context=context)    # commands when told
        command = ctl.create_publisher(Float64MultiArray, 'pnac/command', qos.COMMAND)
        applied = ctl.create_publisher(Float64MultiArray, 'pnac/applied_gains', qos.LATCHED)
        theta0 = load_safe_region('arm_safe_region.yaml')[1]
        applied.publish(messages.array_message(theta0, 'applied episode=0'))
        spinner = Spinner(context, [sim, ctl])

        def seen(values):
            return next((r.step for r in list(ctl.records) if r.has_action and
                         np.array_equal(r.action, values)), None)
        try:
            spinner.wait_for(lambda: ctl.latest() >= (0, 10), 15, 'ten ticks')
            command.publish(messages.array_message(c1, 'command'))
            spinner.wait_for(lambda: seen(c1) is not None, 5, 'the first command applied')
            s1 = seen(c1)
            spinner.wait_for(lambda: ctl.latest() >= (0, s1 + 30), 5, '30 more ticks')
            command.publish(messages.array_message(c2, 'command'))
            spinner.wait_for(lambda: seen(c2) is not None, 5, 'the second command')
            s2 = seen(c2)
            spinner.wait_for(lambda: sim.exit_code is not None, 10, 'the episode to end')
            spinner.wait_for(lambda: ctl.latest() == (0, 200) and ctl.clocks
                             and ctl.clocks[-1] == 200 * 10_000_000, 5,
                             'the final state and its clock')
        finally:
            spinner.close()
    records = ctl.records
    assert sim.exit_code == 0 and [r.step for r in records] == list(range(201))
    # every state, the first included, went out on a tick: state 0 a period before state 1
    # (from the startup check instead, the next tick could follow it at once)
    assert sim.from_tick == [True] * 201
    # and the timer restarts there (a tick is never early, so this holds under any load)
    assert sim.published_at[1] - sim.published_at[0] >= 0.9 * spec.dt
    # clock_period's default (-1) in real time: a /clock for every tick's state.
    assert ctl.clocks == [r.step * 10_000_000 for r in records]
    held = [r.action.tolist() for r in records[1:]]          # the action of each tick
    assert held == ([[0.0] * 6] * (s1 - 1) + [c1.tolist()] * (s2 - s1)
                    + [c2.tolist()] * (201 - s2))
    assert s1 > 1 and s2 - s1 >= 30                          # each held over many ticks
    env = make_env(spec)                   # and the plant ran on exactly these actions
    try:
        obs, _ = env.reset(seed=episode_seed(0, 0, 0))
        assert np.array_equal(obs, records[0].obs)
        for r in records[1:]:
            obs, reward, *_ = env.step(r.action)
            assert np.array_equal(obs, r.obs) and reward == r.reward, r.step
    finally:
        env.close()


@pytest.mark.timeout(60)
@pytest.mark.parametrize('period', [0.05, 0.025, None])
def test_clock_period_spaces_the_clock_messages(ros_domain, period):
    # None: the parameter's default (-1), which in lock-step is every 0.1 s of sim time.
    given = {} if period is None else {'clock_period': period}
    overrides = {'simulator': dict(given, episodes=2, wait_for_nodes=[
        'controller', 'learner', 'probe', 'clocks']), 'learner': {}, 'controller': {}}
    dt, p_ns = 10_000_000, int(round((0.1 if period is None else period) * 1e9))
    with GraphContext(ros_domain, CONFIG / 'arm.yaml') as context:
        nodes = graph_nodes(context, overrides)
        clocks = StepLog('clocks', 6, context=context)
        sim = nodes[-1]
        spinner = Spinner(context, nodes + [clocks])
        try:
            spinner.wait_for(lambda: sim.exit_code is not None, 40, 'the run')
            end = sim.sim_steps * dt                # the sim time of the last state
            spinner.wait_for(lambda: clocks.clocks and clocks.clocks[-1] > end - p_ns - dt,
                             5, 'the clock of the last period')
        finally:
            spinner.close()
    assert sim.exit_code == 0 and sim.episode == 2 and end > 0
    ticks = clocks.clocks
    gaps = np.diff(ticks)
    assert ticks[0] == 0 and np.all(gaps >= p_ns) and np.all(gaps < p_ns + dt), gaps
    if p_ns % dt == 0:                      # a multiple of the step: exactly every period
        assert ticks == list(range(0, end + 1, p_ns))
    assert len(ticks) < sim.sim_steps / 2   # far fewer than one per state


def test_a_clock_period_between_minus_one_and_zero_is_refused(ros_domain):
    with GraphContext(ros_domain, CONFIG / 'arm.yaml') as context:
        with pytest.raises(ConfigError, match='clock_period: -0.5'):
            SimulatorNode(context=context, parameter_overrides=[
                Parameter('clock_period', value=-0.5)])

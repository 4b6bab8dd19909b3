"""A state lost on its way to the controller is published again; the run stays exact."""

from graph_helpers import CONFIG, graph_nodes, GraphContext, Spinner
from pnac_ros.nodes.controller import ControllerNode
import pytest
from test_nodes import reference, run_graph

DROPPED = {(0, 10), (0, 57), (2, 3)}      # (episode, step): their first delivery is lost


class LossyController(ControllerNode):
    """A controller that never sees the first delivery of the DROPPED states."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.lost = set()

    def _on_step(self, msg):
        rec = self.decoder.decode(msg)
        key = (rec.episode, rec.step)
        if key in DROPPED and key not in self.lost:
            self.lost.add(key)
            return
        super()._on_step(msg)


@pytest.mark.timeout(120)
def test_a_lost_state_goes_out_again_and_the_gains_equal_the_in_process_run(ros_domain):
    probe, sim = run_graph(ros_domain, 'ubot', 3, controller_class=LossyController,
                           simulator={'state_repeat': 0.2, 'clock_period': 0.0})
    record, expected = reference('ubot', 3)
    assert sim.exit_code == 0 and sim.repeated == len(DROPPED)
    assert probe.by_episode(probe.gains) == expected            # the learner skipped repeats
    assert probe.by_episode(probe.applied) == expected
    assert sim.returns == record['returns']
    assert len(probe.step_stamps) == record['steps'] + 3 + len(DROPPED)   # the repeats too
    steps = [c for c in probe.commands if 'step' in c[0]]
    assert len(steps) == record['steps']                        # still one draw per state


@pytest.mark.timeout(60)
def test_without_repeats_a_lost_state_ends_the_run_at_step_timeout(ros_domain):
    overrides = {'simulator': {'episodes': 3, 'state_repeat': 0.0, 'step_timeout': 1.0,
                               'wait_for_nodes': ['controller', 'learner']}}
    with GraphContext(ros_domain, CONFIG / 'ubot.yaml') as context:
        nodes = graph_nodes(context, overrides, probe=False, controller=LossyController)
        sim = nodes[-1]
        spinner = Spinner(context, nodes)
        try:
            spinner.wait_for(lambda: sim.exit_code is not None, 30, 'the simulator')
        finally:
            spinner.close()
    assert sim.exit_code == 1 and sim.repeated == 0
    assert sim.message == 'timed out after 1 s: no /pnac/command for episode 0 step 10'

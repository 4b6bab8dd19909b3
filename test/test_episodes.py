"""EpisodeReturn: an episode's return from the /pnac/step stream, repeats counted once."""

from types import SimpleNamespace

import numpy as np
from pnac_ros.live.view import GraphView
from pnac_ros.wire import messages
from pnac_ros.wire.episodes import EpisodeReturn
from pnac_ros.wire.messages import StepRecord


def _rec(episode, step, reward, final=False):
    return StepRecord(episode, step, reward, False, final, False, step > 0, np.zeros(1),
                      np.zeros(2))


def test_the_return_sums_the_rewards_of_one_episode_and_skips_a_state_sent_again():
    ret = EpisodeReturn()
    stream = [_rec(0, 0, 0.0), _rec(0, 1, -1.0), _rec(0, 1, -1.0),     # step 1 again
              _rec(0, 2, -2.5), _rec(0, 3, -0.5, final=True)]
    assert [ret.add(r) for r in stream] == [None, None, None, None, -4.0]
    assert ret.add(_rec(0, 3, -0.5, final=True)) is None    # the final state again
    assert ret.add(_rec(1, 0, 0.0)) is None and ret.add(_rec(1, 1, -2.0, final=True)) == -2.0


def test_a_reader_that_joins_mid_episode_reports_nothing_for_it():
    ret = EpisodeReturn()
    assert ret.add(_rec(4, 7, -1.0)) is None and ret.add(_rec(4, 8, -1.0, final=True)) is None
    assert ret.add(_rec(5, 0, 0.0)) is None and ret.add(_rec(5, 1, -3.0, final=True)) == -3.0


def test_the_monitor_view_counts_a_state_sent_again_once():
    enc = messages.StepEncoder(messages.step_names(1, 2))
    view = SimpleNamespace(decoder=messages.StepDecoder(), episode={
        'episode': None, 'step': None, 'return_so_far': 0.0, 'whole': False,
        'last_return': None, 'last_episode': None, 'episodes_finished': 0})

    def send(step, reward, final=False):
        GraphView._on_step(view, enc.encode(messages.time_msg(step), 3, step, reward,
                                            (False, final, False, step > 0), np.zeros(1),
                                            np.zeros(2)))
    for step, reward in [(0, 0.0), (1, -1.0), (1, -1.0), (2, -2.0)]:
        send(step, reward)
    send(3, -0.5, final=True)
    send(3, -0.5, final=True)           # the final state again (a new reader's copy)
    assert view.episode['episodes_finished'] == 1 and view.episode['last_return'] == -3.5

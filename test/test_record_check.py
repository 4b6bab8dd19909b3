"""The record check's completeness: a killed learner's last gains message is not an extra."""

from pnac_ros.bags.record_check import completeness


def _gains(seq, episode, values=(0.5, 0.5)):
    return {'topic': '/pnac/gains', 'label': f'gains episode={episode} seq={seq}',
            'values': list(values), 'time': seq}


def _summary(heard, deaths=()):
    summary = {'published_gains_tags': [m['label'] for m in heard],
               'published_gains': [m['values'] for m in heard],
               'applied_gains_tags': [], 'applied_gains': []}
    if deaths:
        summary['learner_deaths'] = list(deaths)
    return summary


def test_the_last_gains_of_a_killed_learner_are_not_counted_as_extra():
    heard = [_gains(100, 0), _gains(200, 5)]
    last = _gains(300, 7)                       # reached the recorder, not the monitor
    resumed = _gains(500, 7)                    # the respawned learner's, heard by both
    bag = heard + [last, resumed]
    summary = _summary(heard + [resumed], deaths=[400])
    c = completeness(bag, summary)
    assert c['complete'] and c['extra'] == [] and not c['missing']
    assert [r['tag'] for r in c['last_words']] == ['gains episode=7 seq=300']
    # without the death it is an extra, as before
    c = completeness(bag, _summary(heard + [resumed]))
    assert not c['complete'] and [r['tag'] for r in c['extra']] == ['gains episode=7 seq=300']


def test_only_the_newest_unheard_message_before_a_death_is_excused():
    heard = [_gains(100, 0)]
    bag = heard + [_gains(150, 1), _gains(300, 2), _gains(600, 3)]
    c = completeness(bag, _summary(heard, deaths=[400]))
    # 300 is the last before the death; 150 (an older gap) and 600 (after it) stay extra
    assert [r['tag'] for r in c['last_words']] == ['gains episode=2 seq=300']
    assert sorted(r['tag'] for r in c['extra']) == ['gains episode=1 seq=150',
                                                    'gains episode=3 seq=600']
    assert not c['complete']
    # a message the monitor heard after the unheard one: not the learner's last words
    heard = [_gains(100, 0), _gains(350, 2)]
    c = completeness(heard + [_gains(300, 1)], _summary(heard, deaths=[400]))
    assert c['last_words'] == [] and [r['tag'] for r in c['extra']] == ['gains episode=1 seq=300']
    # a missing message is never excused
    c = completeness([_gains(100, 0)], _summary([_gains(100, 0), _gains(300, 1)], [400]))
    assert not c['complete'] and [r['tag'] for r in c['missing']] == ['gains episode=1 seq=300']


def test_a_killed_learners_last_words_with_epoch_sequence_numbers():
    # bringup's learners number their gains epoch * 2^32 + n (a respawn: a newer epoch),
    # and bringup notes each death in wall-clock ns (about 1.8e18) and the newest seq
    # it had heard then. The run of test_faults that failed once: the killed learner's
    # 2^32 + 8 reached the recorder and not the monitor, which had heard up to 2^32 + 7.
    e1, e2 = 1 << 32, 2 << 32
    heard = [_gains(e1 + 1, 0), _gains(e1 + 7, 6)]
    last = _gains(e1 + 8, 7)
    resumed = [_gains(e2 + 1, 7), _gains(e2 + 24, 30)]
    summary = _summary(heard + resumed, deaths=[1_798_185_667_615_715_553])
    summary['learner_deaths_heard'] = [e1 + 7]
    c = completeness(heard + [last] + resumed, summary)
    assert c['complete'], c
    assert [r['tag'] for r in c['last_words']] == [f'gains episode=7 seq={e1 + 8}']
    # an unheard message of the respawned learner (another epoch) is never excused
    c = completeness(heard + [last] + resumed + [_gains(e2 + 30, 31)], summary)
    assert [r['tag'] for r in c['extra']] == [f'gains episode=31 seq={e2 + 30}']
    # nor an older gap of the killed learner: only its newest
    c = completeness(heard + [_gains(e1 + 5, 4), last] + resumed, summary)
    assert [r['tag'] for r in c['extra']] == [f'gains episode=4 seq={e1 + 5}']
    # the summary before learner_deaths_heard: the wall time excuses nothing (the bug)
    del summary['learner_deaths_heard']
    c = completeness(heard + [last] + resumed, summary)
    assert not c['complete'] and [r['tag'] for r in c['extra']] == [
        f'gains episode=7 seq={e1 + 8}']

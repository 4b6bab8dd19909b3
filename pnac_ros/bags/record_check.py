"""
The two record checks of `pnac audit`: who sent the gains, and whether the bag holds them all.

``authentication(gains, key)``: every /pnac/gains message whose code verifies with the run's
key is the learner's, every /pnac/applied_gains one the controller's (the others are
foreign, counted, and never part of the record); every signed applied answer with
``seq=S > 0`` must repeat the
values of the learner's gains with that sequence number (the controller applied nothing
else). An applied answer whose gains message the bag lacks cannot be checked: it is counted apart
(``applied_without_gains_in_bag``; the completeness check names the missing message).
``completeness(gains, summary)``: the bag's learner gains and applied gains against
summary.json's lists (``published_gains_tags`` / ``applied_gains_tags`` with their values),
message by message; a message the summary lists and the bag lacks is missing (the record
is incomplete), one the bag holds and the summary lacks is extra. Gains are compared by
their tag without the code (it holds the episode and the sequence number) and values.
One kind of extra is expected and not counted against the record: a learner's last gains
message before it was killed (``last_words``). A reliable writer killed mid-delivery can
reach one reader (the recorder) and not another (bringup's monitor); such a message is the
newest of the killed learner's: newer than the newest one the monitor had heard when
bringup saw the death (summary.json's ``learner_deaths_heard``) and of the same start
epoch (the sequence number's high 32 bits, pnac_ros.nodes.gains_writer: a respawned
learner's have a newer one). ``learner_deaths`` holds the wall time of each death, for
people; compared with sequence numbers (as before ``learner_deaths_heard``) it excused
nothing, since they are on another scale, and a killed learner's last words failed the
record check of a run that was complete.
"""

from collections import Counter
import json
from pathlib import Path

from pnac_ros.wire.gains_auth import split_mac
from pnac_ros.wire.tags import seq_of

__all__ = ['authentication', 'completeness', 'load_summary']

GAINS, APPLIED = '/pnac/gains', '/pnac/applied_gains'
KINDS = {GAINS: 'gains', APPLIED: 'applied'}        # the kind each topic's code signs


def _key(m):
    return m['topic'], split_mac(m['label'])[0], tuple(float(v) for v in m['values'])


def signed(m, key):
    """Return True if a decoded gains or applied-gains message verifies as its kind."""
    return key.verify(m['label'], m['values'], KINDS[m['topic']])


def authentication(gains, key):
    """Return the authentication section of the audit for decoded gain messages `gains`."""
    learner = {}
    foreign, foreign_applied, unmatched = [], 0, []
    for m in gains:
        if not signed(m, key):
            if m['topic'] == GAINS:
                foreign.append(m)
            else:
                foreign_applied += 1
        elif m['topic'] == GAINS:
            learner[seq_of(m['label'])] = tuple(float(v) for v in m['values'])
    unheard = []            # applied gains whose gains message is not in the bag
    for m in gains:
        seq = seq_of(m['label'])
        if m['topic'] != APPLIED or seq == 0 or not signed(m, key):
            continue
        if seq not in learner:
            unheard.append(m)
        elif learner[seq] != tuple(float(v) for v in m['values']):
            unmatched.append(m)
    return {'learner_gains': len(learner), 'foreign_gains': len(foreign),
            'foreign_applied_gains': foreign_applied,
            'applied_not_from_learner': len(unmatched),
            'applied_without_gains_in_bag': len(unheard),
            'first_foreign': _brief(foreign[0]) if foreign else None,
            'first_applied_not_from_learner': _brief(unmatched[0]) if unmatched else None,
            'ok': not unmatched}


def _brief(m):
    return {'topic': m['topic'], 'time': m['time'], 'tag': split_mac(m['label'])[0],
            'gains': list(m['values'])}


def load_summary(path):
    """Return summary.json at `path` (ValueError naming the file and the key)."""
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise ValueError(f'{path}: cannot read the run summary: {exc}') from None
    for key in ('published_gains', 'published_gains_tags', 'applied_gains',
                'applied_gains_tags'):
        if not isinstance(data.get(key), list):
            raise ValueError(f'{path}: {key}: missing (a summary.json of `pnac bringup`)')
    for kind in ('published', 'applied'):
        if len(data[f'{kind}_gains']) != len(data[f'{kind}_gains_tags']):
            raise ValueError(f'{path}: {kind}_gains and {kind}_gains_tags differ in length')
    return data


def completeness(gains, summary, key=None):
    """Return the completeness section: the bag's gains against the summary's."""
    foreign = Counter((GAINS, split_mac(f['tag'])[0], tuple(float(v) for v in f['values']))
                      for f in summary.get('foreign_gains', []))
    expected = Counter()
    for kind, topic in (('published', GAINS), ('applied', APPLIED)):
        for label, values in zip(summary[f'{kind}_gains_tags'], summary[f'{kind}_gains']):
            expected[(topic, split_mac(label)[0], tuple(float(v) for v in values))] += 1
    held = Counter()
    for m in gains:
        k = _key(m)
        if key is not None and not signed(m, key):
            continue                    # a foreign message: not part of the run's record
        if key is None and foreign[k]:
            foreign[k] -= 1
            continue
        held[k] += 1
    # A latched message heard again by a respawned recorder (a new segment) is one message.
    held = Counter({k: min(n, expected[k]) if expected[k] else n for k, n in held.items()})
    missing, extra = expected - held, held - expected
    last_words = _last_words(extra, summary)
    extra -= last_words
    return {'expected': sum(expected.values()), 'held': sum(held.values()),
            'missing': [_row(k, n) for k, n in missing.items()],
            'extra': [_row(k, n) for k, n in extra.items()],
            'last_words': [_row(k, n) for k, n in last_words.items()],
            'complete': not missing and not extra}


def _last_words(extra, summary):
    """Return the extra learner gains that a killed learner sent last (module docstring)."""
    out = Counter()
    floors = summary.get('learner_deaths_heard')
    if floors is not None:
        for floor in floors:
            epoch = int(floor) >> 32
            newest = [k for k in extra if k[0] == GAINS and k not in out
                      and seq_of(k[1]) > floor and seq_of(k[1]) >> 32 == epoch]
            if newest:      # the newest one only: the learner was killed after sending it
                out[max(newest, key=lambda k: seq_of(k[1]))] = 1
        return out
    # a summary without learner_deaths_heard: deaths on the sequence numbers' own scale
    heard = sorted(seq_of(label) for label in summary['published_gains_tags'])
    for death in summary.get('learner_deaths', []):
        before = [s for s in heard if s < death]
        floor = before[-1] if before else 0
        newest = [k for k in extra if k[0] == GAINS and floor < seq_of(k[1]) < death]
        if newest:          # the newest one only: the learner was killed after sending it
            k = max(newest, key=lambda k: seq_of(k[1]))
            out[k] = 1
    return out


def _row(k, n):
    return {'topic': k[0], 'tag': k[1], 'gains': list(k[2]), 'count': n}

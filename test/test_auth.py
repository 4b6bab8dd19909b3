"""Gains authentication: the key file, the code, and the controller's gate (no ROS graph)."""

import os
import stat

import numpy as np
from pnac_ros.config.regions import load_safe_region
from pnac_ros.nodes.gate import GainsGate
from pnac_ros.wire.gains_auth import create_key_file, GainsKey, load_key, next_seq, split_mac
from pnac_ros.wire.messages import parse_tag
import pytest
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, MultiArrayLayout


def _key(tmp_path, name='k'):
    return GainsKey.from_file(create_key_file(tmp_path / name))


def test_key_file_is_private_random_and_never_overwritten(tmp_path):
    path = create_key_file(tmp_path / 'gains.key')
    assert stat.S_IMODE(os.stat(path).st_mode) == 0o600
    assert len(load_key(path)) == 32
    before = path.read_bytes()
    with pytest.raises(FileExistsError):
        create_key_file(path)
    assert path.read_bytes() == before
    assert load_key(create_key_file(tmp_path / 'other')) != load_key(path)


@pytest.mark.parametrize('text, words', [('zz' * 20, 'hexadecimal'), ('ab' * 8 + 'a', 'hex'),
                                         ('ab' * 4, 'at least 16')])
def test_bad_key_files_are_named(tmp_path, text, words):
    path = tmp_path / 'bad.key'
    path.write_text(text)
    path.chmod(0o600)
    with pytest.raises(ValueError, match=f'{path}.*{words}'):
        load_key(path)
    with pytest.raises(ValueError, match='missing.key.*cannot read'):
        load_key(tmp_path / 'missing.key')


@pytest.mark.parametrize('mode', [0o640, 0o604, 0o644])
def test_a_key_file_others_can_read_is_refused_with_the_chmod(tmp_path, mode):
    path = create_key_file(tmp_path / 'gains.key')
    path.chmod(mode)
    with pytest.raises(ValueError, match=f'{path}: .*readable by group or others '
                                         f'\\(mode {mode:04o}\\).*chmod 600 {path}'):
        load_key(path)
    with pytest.raises(ValueError, match='chmod 600'):
        GainsKey.from_file(path)
    path.chmod(0o400)                       # owner-only, read-only: accepted
    assert len(load_key(path)) == 32


def test_code_covers_values_tag_and_sequence(tmp_path):
    key = _key(tmp_path)
    theta = np.array([35.0, 6.0])
    label = key.sign('gains episode=3 seq=17', theta)
    assert key.verify(label, theta)
    assert key.verify(label, [35.0, 6.0])                     # lists and arrays alike
    assert not key.verify(label, theta + [0.0, 1e-12])          # any change of the values
    head, code = split_mac(label)
    for forged in ('gains episode=4 seq=17', 'gains episode=3 seq=18'):
        assert not key.verify(f'{forged} mac={code}', theta)    # the tag is signed
    assert not key.verify(head, theta)                          # no code at all
    assert not _key(tmp_path, 'other').verify(label, theta)     # another key
    assert parse_tag(_msg(theta, label))[1] == {'episode': 3, 'seq': 17}
    assert 'k' in repr(key) and load_key(tmp_path / 'k').hex() not in repr(key)


def test_sequence_numbers_rise_strictly():
    a = next_seq(0)
    b = next_seq(a)
    assert b > a and next_seq(b + 10**12) == b + 10**12 + 1


def _msg(theta, label):
    return Float64MultiArray(layout=MultiArrayLayout(dim=[MultiArrayDimension(
        label=label, size=len(theta), stride=len(theta))]), data=[float(x) for x in theta])


@pytest.fixture
def region():
    return load_safe_region('ubot_safe_region.yaml')[0]


def _check(gate, theta, label):
    return gate.check(_msg(theta, label).data, label)[0]


def test_gate_applies_only_authenticated_new_safe_gains(tmp_path, region):
    key = _key(tmp_path)
    gate = GainsGate(region, 2, True, key, max_rate=20.0)
    inside = [50.0, 5.0]
    assert region.contains(np.array(inside))
    assert _check(gate, inside, 'gains episode=1').reason == 'not authenticated (no code)'
    forged = 'gains episode=1 seq=5 mac=' + '0' * 64
    assert _check(gate, inside, forged).reason == 'not authenticated (wrong code)'
    first = key.sign('gains episode=1 seq=5', inside)
    v = _check(gate, inside, first)
    assert v.reason == '' and not v.foreign and v.seq == 5
    gate.applied(v)
    replay = _check(gate, inside, first)
    assert replay.foreign and 'replayed' in replay.reason
    older = key.sign('gains episode=2 seq=4', [60.0, 5.0])
    assert 'replayed' in _check(gate, [60.0, 5.0], older).reason
    outside = key.sign('gains episode=2 seq=6', [21.0, 0.5])
    v = _check(gate, [21.0, 0.5], outside)
    assert 'outside the safe region' in v.reason and not v.foreign
    newer = key.sign('gains episode=2 seq=7', [60.0, 5.0])
    assert _check(gate, [60.0, 5.0], newer).reason == ''


def test_a_signed_deployment_message_is_not_applied_as_gains(tmp_path, region):
    """The learner signs /pnac/deployment with the gains key: replayed on /pnac/gains, no."""
    key = _key(tmp_path)
    gate = GainsGate(region, 2, True, key, max_rate=20.0)
    deployment = key.sign('deployment tests=1 test=0 deployed=1 episode=9 seq=8', [60.0, 5.0])
    v = _check(gate, [60.0, 5.0], deployment)
    assert v.foreign and "a signed 'deployment' message, not gains" in v.reason
    assert gate.last_seq == 0               # nothing applied
    gains = key.sign('gains episode=9 seq=9', [60.0, 5.0])
    assert _check(gate, [60.0, 5.0], gains).reason == ''


def test_foreign_flood_does_not_use_up_the_rate_limit(tmp_path, region):
    key = _key(tmp_path)
    gate = GainsGate(region, 2, True, key, max_rate=5.0)
    for i in range(200):
        assert _check(gate, [50.0, 5.0], f'gains episode={i}').foreign
    label = key.sign('gains episode=1 seq=1', [50.0, 5.0])
    assert _check(gate, [50.0, 5.0], label).reason == ''
    # Without a key every message counts, as before authentication existed.
    open_gate = GainsGate(region, 2, True, None, max_rate=5.0)
    reasons = [_check(open_gate, [50.0, 5.0], 'gains').reason for _ in range(7)]
    assert reasons[:5] == [''] * 5 and 'per second' in reasons[6]

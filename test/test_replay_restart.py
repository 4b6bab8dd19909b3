"""
No replay across runs and restarts: codes bound to the run, start epochs, the controller's record.

A key reused across runs: a message of another run id, task or region does not verify. A
restarted controller (``state_file``) refuses what it had applied before the restart and
takes the learner's latched gains again; a resumed learner's gains are newer than its
earlier ones even with the wall clock set back (the start epoch beside its checkpoint).
"""

import hashlib
import hmac
import json
import time

from graph_helpers import CONFIG, GraphContext, Spinner
import numpy as np
from pnac_ros.config.regions import ConfigError, load_safe_region
from pnac_ros.config.run_binding import (binding_from_metadata, check_run_id, region_digest,
                                         run_binding, task_digest)
from pnac_ros.config.start_epoch import epoch_file, next_epoch
from pnac_ros.nodes.controller import ControllerNode
from pnac_ros.wire import messages
from pnac_ros.wire.gains_auth import create_key_file, epoch_seq, GainsKey, load_key
import pytest
from rclpy.parameter import Parameter


# -- the binding ---------------------------------------------------------------------------

def test_a_code_binds_the_run_id_the_task_and_the_region(tmp_path):
    region, _ = load_safe_region('ubot_safe_region.yaml')
    key = GainsKey.from_file(create_key_file(tmp_path / 'k'))
    own = run_binding('run-1', task_digest('ubot'), region_digest(region))
    moved = region.__class__(region.A, region.b + 1e-9, region.gain_names)
    others = [run_binding('run-2', task_digest('ubot'), region_digest(region)),
              run_binding('run-1', task_digest('arm'), region_digest(region)),
              run_binding('run-1', task_digest('file', 'robot: {}'), region_digest(region)),
              run_binding('run-1', task_digest('ubot'), region_digest(moved)), '']
    label = key.bound(own).sign('gains episode=1 seq=5', [50.0, 5.0])
    assert key.bound(own).verify(label, [50.0, 5.0])
    for other in others:
        assert other != own and not key.bound(other).verify(label, [50.0, 5.0]), other
    assert 'run-1' in repr(key.bound(own)) and key.bound(own).binding == own


def test_an_unbound_key_signs_as_version_1(tmp_path):
    """Bags recorded before run ids verify: the unbound code is the v1 HMAC, computed here."""
    path = create_key_file(tmp_path / 'k')
    head, values = 'gains episode=1 seq=5', np.array([50.0, 5.0])
    expected = hmac.new(load_key(path), b'pnac_ros gains v1\n' + head.encode() + b'\n'
                        + values.astype('<f8').tobytes(), hashlib.sha256).hexdigest()
    assert GainsKey.from_file(path).code(head, values) == expected
    assert GainsKey.from_file(path).bound('run=x task=y region=z').code(head, values) != expected


@pytest.mark.parametrize('run_id', ['has space', 'é', 'x' * 65, 'a;b'])
def test_a_bad_run_id_is_an_error_naming_it(run_id):
    with pytest.raises(ConfigError, match=r'run_id: .*expected 1-64 characters'):
        check_run_id(run_id)


def test_a_bags_binding_comes_from_its_metadata_and_older_bags_stay_unbound():
    region, _ = load_safe_region('ubot_safe_region.yaml')
    record = {'pnac_run': {'parameters': json.dumps({'run_id': 'r7', 'task': 'ubot'})}}
    assert binding_from_metadata(record, region) == run_binding(
        'r7', task_digest('ubot'), region_digest(region))
    older = {'pnac_run': {'parameters': json.dumps({'task': 'ubot'})}}
    assert binding_from_metadata(older, region) is None


# -- the learner's start epoch -------------------------------------------------------------

def test_the_start_epoch_counts_starts_and_a_bad_file_is_an_error(tmp_path):
    ckpt = tmp_path / 'learner_checkpoint.npz'
    assert [next_epoch(ckpt) for _ in range(3)] == [1, 2, 3]
    assert json.loads(epoch_file(ckpt).read_text()) == {'epoch': 3}
    assert epoch_seq(3, 1) > epoch_seq(2, 2**32 - 1)       # every later start is newer
    epoch_file(ckpt).write_text('{"epoch": "3"}')
    with pytest.raises(ConfigError, match=f'{epoch_file(ckpt)}: epoch: expected an integer'):
        next_epoch(ckpt)
    epoch_file(ckpt).write_text('{')
    with pytest.raises(ConfigError, match='cannot read the start count'):
        next_epoch(ckpt)
    assert epoch_file(ckpt).read_text() == '{'              # not overwritten


# -- a restarted controller ------------------------------------------------------------------

def _controller(context, key_path, state, run_id='run-a'):
    return ControllerNode(context=context, parameter_overrides=[
        Parameter('gains_key_file', value=str(key_path)), Parameter('run_id', value=run_id),
        Parameter('state_file', value=str(state))])


def _wait_written(node, writes):
    end = time.monotonic() + 10
    while node.record.writes < writes:
        assert time.monotonic() < end, 'the state file was not written within 10 s'
        time.sleep(0.01)


def test_a_restarted_controller_refuses_a_message_captured_before_the_restart(
        ros_domain, tmp_path):
    key_path, state = create_key_file(tmp_path / 'gains.key'), tmp_path / 'state.json'
    with GraphContext(ros_domain, CONFIG / 'ubot.yaml') as context:
        first = _controller(context, key_path, state)
        key = first.gate.key
        old = messages.array_message([45.0, 4.0], key.sign('gains episode=1 seq=10',
                                                           [45.0, 4.0]))
        latest = messages.array_message([46.0, 4.5], key.sign('gains episode=2 seq=11',
                                                              [46.0, 4.5]))
        for msg in (old, latest):
            first._on_gains(msg)
        assert first.theta.tolist() == [46.0, 4.5] and first.rejected == 0
        _wait_written(first, 1)
        first.destroy_node()
        saved = json.loads(state.read_text())
        assert saved['gains'] == [46.0, 4.5] and saved['binding'] == key.binding

        second = _controller(context, key_path, state)
        try:
            assert second.theta.tolist() == [46.0, 4.5]         # restored, not the initial
            second._on_gains(old)                   # captured before the restart, replayed
            assert second.foreign == 1 and 'replayed' in second.last_rejection
            second._on_gains(latest)                # the learner's latched gains again
            assert second.foreign == 1 and second.rejected == 1
            newer = key.sign('gains episode=3 seq=12', [47.0, 5.0])
            second._on_gains(messages.array_message([47.0, 5.0], newer))
            assert second.theta.tolist() == [47.0, 5.0] and second.rejected == 1
            _wait_written(second, 1)
        finally:
            second.destroy_node()
        # Without the state file the same replay would be applied (the control).
        state.rename(tmp_path / 'kept.json')
        bare = _controller(context, key_path, tmp_path / 'none.json')
        try:
            bare._on_gains(old)
            assert bare.theta.tolist() == [45.0, 4.0] and bare.foreign == 0
        finally:
            bare.destroy_node()


def test_a_state_file_of_another_run_is_not_used_and_a_forged_one_is_an_error(
        ros_domain, tmp_path):
    key_path, state = create_key_file(tmp_path / 'gains.key'), tmp_path / 'state.json'
    with GraphContext(ros_domain, CONFIG / 'ubot.yaml') as context:
        first = _controller(context, key_path, state, run_id='run-a')
        label = first.gate.key.sign('gains episode=1 seq=10', [45.0, 4.0])
        first._on_gains(messages.array_message([45.0, 4.0], label))
        _wait_written(first, 1)
        first.destroy_node()
        other = _controller(context, key_path, state, run_id='run-b')
        try:
            assert other.theta.tolist() != [45.0, 4.0] and other.gate.last_seq == 0
        finally:
            other.destroy_node()
        saved = json.loads(state.read_text())          # not replaced: nothing was applied
        assert saved['label'] == label
        saved['gains'] = [60.0, 4.0]                    # an edited record: not the key's
        state.write_text(json.dumps(saved))
        with pytest.raises(ConfigError, match=f'state_file {state}: .*does not verify'):
            _controller(context, key_path, state, run_id='run-a')
        assert json.loads(state.read_text())['gains'] == [60.0, 4.0]    # left as it was


# -- a restarted learner with its clock set back -------------------------------------------

@pytest.mark.parametrize('with_checkpoint', [True, False])
def test_a_restarted_learner_sets_the_gains_with_the_wall_clock_set_back(
        ros_domain, tmp_path, monkeypatch, with_checkpoint):
    """Its start epoch, not the clock, orders its gains; by the clock they are refused."""
    from pnac_ros.nodes.learner import LearnerNode
    key_path = create_key_file(tmp_path / 'gains.key')
    keyed = {'gains_key_file': str(key_path), 'run_id': 'run-c'}
    more = {'checkpoint_file': str(tmp_path / 'ckpt.npz')} if with_checkpoint else {}

    def start_learner(spinner):
        values = dict(keyed, gains_readers=['controller'], **more)
        node = LearnerNode(context=context, parameter_overrides=[
            Parameter(k, value=v) for k, v in values.items()])
        spinner.executor.add_node(node)
        return node
    with GraphContext(ros_domain, CONFIG / 'ubot.yaml') as context:
        controller = ControllerNode(context=context, parameter_overrides=[
            Parameter(k, value=v) for k, v in keyed.items()])
        spinner = Spinner(context, [controller])
        try:
            first = start_learner(spinner)
            spinner.wait_for(lambda: controller.gate.last_seq > 0, 20, 'the first gains')
            applied = controller.gate.last_seq
            spinner.executor.remove_node(first)
            first.destroy_node()
            real = time.time_ns
            monkeypatch.setattr(time, 'time_ns', lambda: real() - 86_400 * 10**9)
            second = start_learner(spinner)
            spinner.nodes.append(second)
            spinner.wait_for(lambda: second.writer.published == 1, 20, 'the second gains')
            spinner.wait_for(lambda: controller.received == 2, 10, 'them at the controller')
        finally:
            spinner.close()
    if with_checkpoint:
        assert applied == epoch_seq(1, 1)
        assert controller.gate.last_seq == epoch_seq(2, 1) and controller.foreign == 0
    else:                   # the control: numbered by the clock, a day behind: refused
        assert controller.gate.last_seq == applied and controller.foreign == 1
        assert 'replayed or out of order' in controller.last_rejection

"""`pnac experiment --executor ray` and the peer benchmark's: trials as Ray tasks, locally."""

import json
from pathlib import Path
import subprocess
import sys

from pnac_ros.cli import main
from pnac_ros.config.params import load_parameters
from pnac_ros.experiment.ray_tasks import ray_map
from pnac_ros.experiment.run import run_experiment
import pytest

TIMING = ('seconds', 'steps_per_second')
ROOT = Path(__file__).resolve().parents[1]


def _untimed(records):
    """Return the records as JSON text without their timing fields."""
    return json.dumps([{k: v for k, v in r.items() if k not in TIMING} for r in records],
                      sort_keys=True)


@pytest.mark.timeout(300)
def test_ray_tasks_give_the_local_pools_records_byte_for_byte(tmp_path, capsys):
    import ray as ray_package
    params = load_parameters('arm.yaml', overrides={'seed': 3})
    local = run_experiment(params, ['pnac', 'nac'], 2, 3, workers=2, progress=False)
    # A Ray instance that is already running (as a cluster at --address is): both calls
    # join it and leave it running. An instance the command starts itself is the peer
    # benchmark's below.
    ray_package.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        ray = run_experiment(params, ['pnac', 'nac'], 2, 3, workers=2, progress=False,
                             executor='ray')
        assert ray_package.is_initialized()
        # The command line: the same records through --executor ray, in results.json.
        out = tmp_path / 'exp'
        assert main(['experiment', 'arm', '--algorithms', 'pnac,nac', '--trials', '2',
                     '--episodes', '3', '--seed', '3', '--workers', '2', '--executor', 'ray',
                     '--out', str(out), '--json', '--no-progress']) == 0
    finally:
        ray_package.shutdown()
    assert len(ray) == 4 and [r['algorithm'] for r in ray] == ['pnac', 'pnac', 'nac', 'nac']
    assert _untimed(ray) == _untimed(local)
    written = json.loads((out / 'results.json').read_text())['records']
    assert _untimed(written) == _untimed(local)
    capsys.readouterr()


def test_a_ray_instance_that_does_not_start_is_reported_and_stopped(monkeypatch):
    import ray as ray_package
    calls = []
    monkeypatch.setattr(ray_package, 'init', lambda **kw: (_ for _ in ()).throw(
        Exception('The current node timed out during startup.')))
    monkeypatch.setattr(ray_package, 'shutdown', lambda: calls.append('shutdown'))
    with pytest.raises(RuntimeError, match='a local Ray instance did not start: The current '
                       'node timed out'):
        ray_map(len, [([1],)], workers=1)
    assert calls == ['shutdown']


def test_address_without_ray_is_refused(tmp_path, capsys):
    assert main(['experiment', 'ubot', '--trials', '1', '--episodes', '1', '--address',
                 '127.0.0.1:6379', '--out', str(tmp_path / 'x'), '--no-progress']) == 1
    assert '--address is for --executor ray' in capsys.readouterr().err
    assert not (tmp_path / 'x').exists()


def _peer(out, *args):
    done = subprocess.run([sys.executable, str(ROOT / 'bench' / 'bench_peer.py'), '--seeds',
                           '2', '--episodes', '3', '--eval-episodes', '2', '--methods',
                           'pnac,safeopt,initial', '--workers', '2', '--out', str(out),
                           '--json', *args], capture_output=True, text=True, cwd=ROOT,
                          timeout=240)
    assert done.returncode == 0, done.stderr
    data = json.loads((out / 'peer.json').read_text())

    def untimed(rows):          # the records' and the table's timing fields aside
        return [{k: v for k, v in r.items() if 'seconds' not in k and '_ms_' not in k}
                for r in rows]
    return json.dumps([untimed(data['records']), data['initial_evaluation'],
                       untimed(data['rows'])], sort_keys=True)


@pytest.mark.timeout(300)
def test_the_peer_benchmark_on_ray_gives_the_local_pools_records(tmp_path):
    local = _peer(tmp_path / 'local')
    assert _peer(tmp_path / 'ray', '--executor', 'ray') == local
    refused = subprocess.run([sys.executable, str(ROOT / 'bench' / 'bench_peer.py'),
                              '--address', '127.0.0.1:6379', '--out', str(tmp_path / 'x')],
                             capture_output=True, text=True, cwd=ROOT, timeout=60)
    assert refused.returncode == 2 and '--address is for --executor ray' in refused.stderr
    assert not (tmp_path / 'x').exists()

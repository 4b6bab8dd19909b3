"""The stress script's own smoke run: one fresh clone, one busy loop, a small command."""

import json
from pathlib import Path
import subprocess
import sys

import pytest

ROOT = Path(__file__).resolve().parents[1]
VENV = Path(sys.prefix)
pytestmark = pytest.mark.timeout(240)


def _stress(tmp_path, command):
    out = subprocess.run([sys.executable, str(ROOT / 'bench' / 'stress_ci.py'), '--runs', '1',
                          '--loops', '1', '--timeout', '180', '--venv', str(VENV),
                          '--logs', str(tmp_path), '--command', command, '--json'],
                         capture_output=True, text=True, timeout=220)
    return out.returncode, json.loads(out.stdout.splitlines()[-1])


def test_a_passing_run_is_reported_and_the_busy_loops_end(tmp_path):
    code, report = _stress(tmp_path, '.venv/bin/python -m pytest -q -p no:cacheprovider '
                                     'test/test_auth.py')
    assert code == 0 and report['ok'], Path(report['runs'][0]['log']).read_text()
    run = report['runs'][0]
    assert run['exit'] == 0 and run['counts'].get('passed', 0) >= 8 and not run['failed_tests']
    assert report['loops_running_after'] == 0
    assert Path(run['log']).read_text().count('passed') >= 1


def test_a_failing_run_fails_the_session_and_names_the_test(tmp_path):
    code, report = _stress(tmp_path, "printf 'FAILED test/test_x.py::test_y - boom\\n"
                                     "1 failed, 2 passed in 0.1s\\n'; exit 1")
    assert code == 1 and not report['ok']
    run = report['runs'][0]
    assert run['exit'] == 1 and run['counts'] == {'failed': 1, 'passed': 2}
    assert run['failed_tests'] == ['test/test_x.py::test_y']

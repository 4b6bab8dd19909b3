"""The typed public API: mypy (mypy.ini, strict) on pnac_ros.core, .config and .wire."""

from pathlib import Path
import subprocess
import sys

import pytest

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / 'mypy.ini'


def _mypy(tmp_path, *targets):
    """Run mypy with the repository's config (cache under tmp_path); return the process."""
    return subprocess.run(
        [sys.executable, '-m', 'mypy', '--config-file', str(CONFIG),
         '--cache-dir', str(tmp_path / 'mypy_cache'), *targets],
        cwd=ROOT, capture_output=True, text=True, timeout=280)


# A cold run (empty cache) takes about 5 s on one core of the development machine;
# the limits leave room for two slow cores that run the rest of the suite meanwhile.
@pytest.mark.timeout(300)
def test_the_public_api_type_checks(tmp_path):
    proc = _mypy(tmp_path)
    assert proc.returncode == 0, f'mypy failed:\n{proc.stdout}{proc.stderr}'
    assert 'Success' in proc.stdout


@pytest.mark.timeout(300)
def test_the_check_fails_on_a_wrong_call(tmp_path):
    # The same config on a caller that passes the wrong types to the core: mypy must fail
    # and name both mistakes (a check that cannot fail proves nothing).
    bad = tmp_path / 'bad_caller.py'
    bad.write_text(
        '"""A caller of the core with wrong argument types."""\n\n'
        'from pnac_ros.core import GaussianLinearPolicy, project\n\n'
        "policy = GaussianLinearPolicy('two', 2, 1.0)\n"
        'x: str = project([0.0], [[1.0]], [[1.0]], [1.0])\n')
    proc = _mypy(tmp_path, str(bad))
    out = proc.stdout + proc.stderr
    assert proc.returncode == 1, f'mypy did not fail:\n{out}'
    assert 'bad_caller.py:5: error' in out and '"GaussianLinearPolicy"' in out, out
    assert 'bad_caller.py:6: error' in out and '[assignment]' in out, out

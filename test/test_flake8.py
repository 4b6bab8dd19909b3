"""Code style, as every ament_python package checks it (ament_flake8)."""

from pathlib import Path
import subprocess
import sys

import pytest

ROOT = Path(__file__).resolve().parents[1]
PATHS = [str(ROOT / p) for p in ('pnac_ros', 'test', 'bench', 'docs', 'setup.py')]


@pytest.mark.flake8
@pytest.mark.linter
def test_flake8():
    # In a fresh interpreter: flake8 forks a pool of workers, and a fork of this pytest
    # worker (rclpy's, tqdm's and other tests' threads alive, some holding locks) could
    # deadlock in the child (seen after test_processes.py left its deliberately
    # deadlocked thread: the pool never answered and the test hit its 300 s timeout).
    proc = subprocess.run([sys.executable, '-m', 'ament_flake8.main', *PATHS],
                          capture_output=True, text=True, timeout=240)
    assert proc.returncode == 0, f'code style errors / warnings:\n{proc.stdout}{proc.stderr}'

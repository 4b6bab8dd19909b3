"""
Stress: `make test` several times in a row, each on a fresh clone, with both cores loaded.

Starts --loops busy loops (``python -c 'while True: pass'``, one per core by default) for
the whole session, then for each of --runs runs clones the repository's HEAD into a new
temporary folder and runs ``make test`` there (the clone makes its own .venv, as CI does),
with a deadline per run. Prints one line per run (exit code, passed/failed counts from
pytest's last line, seconds) and a verdict; exits 1 if any run failed. The busy loops are
this script's own children and are ended when it ends, however it ends. Clones are removed
unless --keep.

--command replaces ``make test`` (e.g. for a quick check of the script itself:
``--command '.venv/bin/python -m pytest -q test/test_auth.py'`` with --venv to reuse an
existing environment instead of making one per clone).
Usage: python bench/stress_ci.py [--runs 5] [--loops 2] [--timeout 2400] [--json]
"""

import argparse
import json
import os
from pathlib import Path
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time

ROOT = Path(__file__).resolve().parents[1]
BUSY = 'while True: pass'


def _counts(text):
    """Return {'passed': n, 'failed': n, ...} from pytest's summary lines in `text`."""
    found = {}
    for line in text.splitlines()[::-1]:
        if re.search(r'\d+ (passed|failed|error)', line):
            for n, word in re.findall(r'(\d+) (passed|failed|errors?|skipped|xfailed|xpassed)',
                                      line):
                found[word.rstrip('s') if word.startswith('error') else word] = int(n)
            break
    return found


def one_run(index, args, log_dir):
    """Clone HEAD, run the command in the clone; return the run's record."""
    work = Path(tempfile.mkdtemp(prefix=f'pnac-stress-{index}-'))
    clone = work / 'repo'
    subprocess.run(['git', 'clone', '-q', str(ROOT), str(clone)], check=True)
    if args.venv:
        os.symlink(Path(args.venv).resolve(), clone / '.venv')
    log = log_dir / f'run{index}.log'
    start = time.monotonic()
    env = dict(os.environ, CI='true')
    env.pop('ROS_DOMAIN_ID', None)      # each test session picks its own
    with open(log, 'w') as f:
        proc = subprocess.Popen(args.command, shell=True, cwd=clone, stdout=f,
                                stderr=subprocess.STDOUT, env=env, start_new_session=True)
        try:
            code = proc.wait(args.timeout)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, 9)
            proc.wait()
            code = 'timeout'
        except KeyboardInterrupt:           # the session is stopped: so is this run
            os.killpg(proc.pid, 9)
            proc.wait()
            raise
    seconds = time.monotonic() - start
    text = log.read_text(errors='replace')
    if not args.keep:
        shutil.rmtree(work, ignore_errors=True)
    counts = _counts(text)
    failed = re.findall(r'^(?:FAILED|ERROR) (\S+)', text, re.M)
    return {'run': index, 'exit': code, 'seconds': round(seconds, 1), 'counts': counts,
            'failed_tests': failed, 'log': str(log)}


def main(argv=None):
    """Run the stress session and report."""
    parser = argparse.ArgumentParser(description=__doc__.strip().split('\n')[0])
    parser.add_argument('--runs', type=int, default=5)
    parser.add_argument('--loops', type=int, default=os.cpu_count() or 2,
                        help='busy loops loading the cores (default: one per core)')
    parser.add_argument('--timeout', type=float, default=2400.0,
                        help='seconds per run before it is killed and counted as failed')
    parser.add_argument('--command', default='make test')
    parser.add_argument('--venv', default=None, help='reuse this .venv in every clone')
    parser.add_argument('--logs', default=None, help='folder for the run logs')
    parser.add_argument('--keep', action='store_true', help='keep the clones')
    parser.add_argument('--json', action='store_true')
    args = parser.parse_args(argv)
    log_dir = Path(args.logs or tempfile.mkdtemp(prefix='pnac-stress-logs-'))
    log_dir.mkdir(parents=True, exist_ok=True)
    # SIGTERM ends the session like Ctrl-C: the busy loops and the run in progress go too.
    signal.signal(signal.SIGTERM, lambda *_: (_ for _ in ()).throw(KeyboardInterrupt()))
    loops = [subprocess.Popen([sys.executable, '-c', BUSY]) for _ in range(args.loops)]
    runs, t0 = [], time.monotonic()
    try:
        for i in range(1, args.runs + 1):
            runs.append(one_run(i, args, log_dir))
            r = runs[-1]
            if not args.json:
                failed = f', failed: {" ".join(r["failed_tests"])}' if r['failed_tests'] else ''
                print(f'run {i}/{args.runs}: exit {r["exit"]}, {r["counts"]}, '
                      f'{r["seconds"]:.0f} s{failed}', flush=True)
    finally:
        for p in loops:
            p.kill()
            p.wait()
    ok = bool(runs) and all(r['exit'] == 0 for r in runs)
    report = {'runs': runs, 'loops': args.loops, 'command': args.command,
              'passed_runs': sum(r['exit'] == 0 for r in runs), 'ok': ok,
              'loops_running_after': sum(p.poll() is None for p in loops),
              'wall_seconds': round(time.monotonic() - t0, 1), 'logs': str(log_dir)}
    if args.json:
        print(json.dumps(report))
    else:
        print(f'{report["passed_runs"]} of {len(runs)} runs passed with {args.loops} busy '
              f'loops, {report["wall_seconds"]:.0f} s; logs in {log_dir}')
    return 0 if ok else 1


if __name__ == '__main__':
    sys.exit(main())

"""
One peer-comparison trial per method on a task, all through one episode loop.

Every method runs pnac_ros.experiment.trial.Trial.episode with the task's parameter file
(pnac_ros.config.tasks.default_params: config/<task>.yaml, config/joint.yaml for
two_joint): the same simulator, the same PD controller with the same exploration
noise (sigma from that file, drawn per step from the same per-trial generator, hence the
same noise for as long as the episodes have the same lengths, i.e. until one method's
episode ends in a fall) and the same episode seeds; they differ only in who chooses the
gains. PNAC and NAC are our agents, run by pnac_ros.experiment.trial.run_trial (the runner
of `pnac experiment`, so whatever it adds, e.g. certified deployments, comes with it);
SafeOpt chooses the gains of each block of
settings['block'] whole episodes (1 on the uBot; bench/peer/safeopt_worker.py in its own
environment) and sees only the block's mean return; the random search is in
bench/peer/random_search.py.

The deployed gains of a record (deployed_gains below) are what the held-out evaluation
judges: record['deployed_gains'] when the method certified a deployment (the random
search; PNAC once run_trial records its deployments), else the final gains (PNAC's last
iterate, SafeOpt's best point).
"""

import json
import os
from pathlib import Path
import subprocess
import time

import numpy as np
from pnac_ros.config.params import load_parameters
from pnac_ros.config.tasks import default_params
from pnac_ros.core import NACAgent
from pnac_ros.core.param_space import ParameterSpacePNAC
from pnac_ros.experiment.run import runner
from pnac_ros.experiment.trial import Trial

# the initial gains' measurement: a trial index no trial uses (20000, where the measurement
# has always been: the uBot's SafeOpt settings are unchanged)
MEASURE_TRIAL = 20000


class FixedGains:
    """The agent interface of Trial.episode with gains that do not change in the episode."""

    def __init__(self, theta):
        self.theta = np.asarray(theta, dtype=float)

    def begin_episode(self):
        """Nothing to prepare."""

    def observe(self, *args, **kwargs):
        """Learn nothing; no update."""
        return None

    def end_episode(self):
        """Nothing to update."""


class LearnerClock:
    """
    The seconds spent in our agent's calls (the learner's overhead) while the clock runs.

    run_trial builds its own agent, so the clock wraps NACAgent's begin_episode, observe
    and end_episode (ParameterSpacePNAC's ask and tell for pnac-ps) for the duration of a
    `with` block (one job per process at a time) and restores them after; `seconds` is
    their running total.
    """

    NAMES = ((NACAgent, ('begin_episode', 'observe', 'end_episode')),
             (ParameterSpacePNAC, ('ask', 'tell')))

    def __init__(self):
        self.seconds, self._saved = 0.0, {}

    def _timed(self, fn):
        def timed(*args, **kwargs):
            start = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                self.seconds += time.perf_counter() - start
        return timed

    def __enter__(self):
        self._saved = {(cls, name): cls.__dict__[name]
                       for cls, names in self.NAMES for name in names}
        for (cls, name), fn in self._saved.items():
            setattr(cls, name, self._timed(fn))
        return self

    def __exit__(self, *exc):
        for (cls, name), fn in self._saved.items():
            setattr(cls, name, fn)


def params(task, algorithm='nac'):
    """
    Return the validated parameters of `task` (its default parameter file), `algorithm`.

    `task` is a task name or the path of a joint task file (bench_peer.py --task-file).
    """
    if task.endswith(('.yaml', '.yml')):
        return load_parameters(default_params(None, task), overrides={
            'algorithm': algorithm, 'task': 'file', 'task_file': task})
    return load_parameters(default_params(task), overrides={'algorithm': algorithm,
                                                            'task': task})


def deployed_gains(record):
    """
    Return the gains a trial record deploys: the hook where certified deployments are read.

    record['deployed_gains'] when present (a method that certifies its deployments: the
    random search here; PNAC's run_trial record once it keeps the deployed gains apart
    from the last iterate), else record['final_gains'] (the last iterate).
    """
    return record.get('deployed_gains', record['final_gains'])


def _record(method, trial):
    return {'method': method, 'trial': trial, 'returns': [], 'fell': [], 'outside': [],
            'gains': [], 'learner_seconds': []}


def _append(record, result, seconds):
    ret, fell, theta, outside, _ = result
    record['returns'].append(float(ret))
    record['fell'].append(bool(fell))
    record['outside'].append(bool(outside))
    record['gains'].append(np.asarray(theta, dtype=float).tolist())
    record['learner_seconds'].append(seconds)


def _fixed(task, trial, episodes):
    """Run `episodes` episodes at the initial gains; return their results and the gains."""
    run = Trial(params(task), trial)
    try:
        run.agent = FixedGains(run.agent.theta)
        return [run.episode(k) for k in range(episodes)], run.agent.theta
    finally:
        run.close()


def measure_initial(task, episodes):
    """
    Return the returns of `episodes` training episodes at the initial gains.

    The training episodes (seeds and noise) of trial index MEASURE_TRIAL, which no trial
    uses: the measurement behind SafeOpt's settings, apart from every trial's episodes and
    from the held-out evaluation seeds.
    """
    results, _ = _fixed(task, MEASURE_TRIAL, episodes)
    return [float(result[0]) for result in results]


def run_ours(task, algorithm, trial, episodes):
    """
    Train `algorithm` (pnac, nac or pnac-ps) for `episodes` episodes; return its record.

    run_trial runs pnac and nac, run_param_trial pnac-ps (pnac_ros.experiment.run.runner).

    `episodes` is the budget of plant episodes: run_trial spends it on training episodes
    ('returns') and on its deployment tests' paired episodes (parameter certify_pairs).
    The record keeps run_trial's 'deployed_gains' and 'deployments' (certificates, each
    with 'at_episode', the plant episodes used when it was decided) and 'plant_episodes'
    when run_trial gives them; learner_seconds per training episode from LearnerClock.
    """
    record = _record(algorithm, trial)
    marks = []

    def progress(n):        # 1 per training episode, 2 x pairs per deployment test
        if n == 1:
            marks.append(clock.seconds)
    with LearnerClock() as clock:
        p = params(task, algorithm)
        ran = runner(p)(p, trial, episodes, progress=progress)
    for key in ('returns', 'fell', 'outside', 'gains', 'final_gains'):
        record[key] = ran[key]
    record['fell'] = [bool(f) for f in record['fell']]
    record['outside'] = [bool(o) for o in record['outside']]
    record['learner_seconds'] = np.diff([0.0] + marks).tolist()
    for key in ('deployed_gains', 'deployments', 'plant_episodes', 'certification_falls',
                'statuses', 'iterates', 'search_sigma'):
        if key in ran:
            record[key] = ran[key]
    return record


def run_initial(task, trial, episodes):
    """Run `episodes` episodes at the initial gains, no learning: the untuned baseline."""
    results, theta = _fixed(task, trial, episodes)
    record = _record('initial', trial)
    for result in results:
        _append(record, result, 0.0)
    record['final_gains'] = theta.tolist()
    return record


class SafeOptClient:
    """bench/peer/safeopt_worker.py (or `worker`) as a child process in its own Python."""

    def __init__(self, python, worker=None):
        worker = worker or Path(__file__).with_name('safeopt_worker.py')
        env = dict(os.environ, OPENBLAS_NUM_THREADS='1', OMP_NUM_THREADS='1')
        self.process = subprocess.Popen([str(python), str(worker)], stdin=subprocess.PIPE,
                                        stdout=subprocess.PIPE, text=True, env=env)

    def ask(self, op, **args):
        """Send one request; return its answer (which may carry 'error')."""
        self.process.stdin.write(json.dumps({op: args}) + '\n')
        self.process.stdin.flush()
        line = self.process.stdout.readline()
        if not line:
            raise RuntimeError(f'safeopt worker exited ({self.process.wait()}) during {op}')
        return json.loads(line)

    def close(self):
        """End the worker (end of input) and wait for it."""
        self.process.stdin.close()
        self.process.wait(timeout=30)


def _no_safe_point(answer, op):
    """Return True for SafeOpt's 'no safe points' answer; raise on any other error."""
    if 'error' not in answer:
        return False
    # SafeOpt: 'There are no safe points to evaluate.'; SafeOptSwarm: 'The safe set is empty.'
    if 'no safe points' in answer['error'] or 'safe set is empty' in answer['error']:
        return True
    raise RuntimeError(f'safeopt worker, {op}: {answer["error"]}')


def _block(run, gains, first, block, episodes):
    """Run episodes first .. first + block - 1 (< episodes) at `gains`; return results."""
    run.agent = FixedGains(gains)
    return [run.episode(k) for k in range(first, min(first + block, episodes))]


def _told(results, floor):
    """Return what SafeOpt is told of a block: its mean return, clipped at `floor`."""
    return max(float(np.mean([result[0] for result in results])), floor)


def _append_block(record, results, learner, pipe):
    """Record a block's episodes, SafeOpt's time and the pipe's spread evenly over them."""
    for result in results:
        record['pipe_seconds'].append(pipe / len(results))
        _append(record, result, learner / len(results))


def run_safeopt(task, trial, episodes, python, settings, worker=None):
    """
    Tune the gains with SafeOpt for `episodes` episodes; return its record.

    SafeOpt chooses the gains of each block of settings['block'] episodes (default 1, the
    uBot's; the last block may be shorter) and is told the block's mean return, clipped
    from below at settings['floor'] (a fall's -340 would otherwise dominate a GP scaled
    for returns of -1 .. -3; the record keeps every episode's true return). Block 0 runs
    the initial safe gains (as for our agents) and seeds SafeOpt's GP; each further block
    runs the gains SafeOpt asks for. learner_seconds is SafeOpt's own time (GP update and
    acquisition), pipe_seconds the rest of the round trips (JSON and the pipe), each
    spread evenly over its block's episodes. Should SafeOpt's safe set become empty (its
    GP no longer trusts even the initial gains), the block runs the initial gains and
    counts as a fallback; so do the final gains. The worker's random generator (the
    swarm's particles) is seeded with the trial index.
    """
    settings = dict(settings)
    floor, block = settings.pop('floor'), settings.pop('block', 1)
    run = Trial(params(task), trial)
    record = _record('safeopt', trial)
    record['pipe_seconds'], record['fallbacks'] = [], 0
    client = SafeOptClient(python, worker)

    def request(op, **args):
        start = time.perf_counter()
        answer = client.ask(op, **args)
        return answer, time.perf_counter() - start - answer.get('seconds', 0.0)
    try:
        x = run.agent.theta.tolist()
        results = _block(run, x, 0, block, episodes)
        told, pipe = request('init', x0=x, y0=_told(results, floor), seed=trial, **settings)
        _no_safe_point(told, 'init')
        record['grid_points'] = told.get('grid_points')
        _append_block(record, results, told['seconds'], pipe)
        for first in range(block, episodes, block):
            answer, pipe_next = request('next')
            if _no_safe_point(answer, 'next'):
                answer['x'] = x
                record['fallbacks'] += 1
            results = _block(run, answer['x'], first, block, episodes)
            told, pipe = request('observe', x=answer['x'], y=_told(results, floor))
            _no_safe_point(told, 'observe')
            _append_block(record, results, answer['seconds'] + told['seconds'],
                          pipe_next + pipe)
        answer, _ = request('maximum')
        if _no_safe_point(answer, 'maximum'):
            answer['x'] = x
            record['fallbacks'] += 1
        record['final_gains'] = answer['x']
    finally:
        client.close()
        run.close()
    return record

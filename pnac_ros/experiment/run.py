"""
Many trials of several algorithms, with a progress bar.

They run in this process, in a local process pool (``workers``), or as Ray tasks
(``executor='ray'``, on a local Ray instance of ``workers`` CPUs or the cluster at
``address``). The records are the same whichever runs them (each trial is seeded by its
index alone); only their timing fields differ.
"""

from concurrent.futures import as_completed, ProcessPoolExecutor
import json
import multiprocessing
import queue
import threading

import numpy as np
from pnac_ros.experiment.param_trial import run_param_trial
from pnac_ros.experiment.ray_tasks import ray_map
from pnac_ros.experiment.trial import run_trial

__all__ = ['EXECUTORS', 'TIMING_FIELDS', 'run_experiment', 'summarise', 'untimed']

EXECUTORS = ('local', 'ray')
TIMING_FIELDS = ('seconds', 'steps_per_second')     # the only fields that differ by run


def runner(params):
    """Return the trial runner of params['algorithm']: pnac-ps explores in parameter space."""
    return run_param_trial if params['algorithm'] == 'pnac-ps' else run_trial


def _job(params, trial, episodes, ticks, evaluate):
    return runner(params)(params, trial, episodes, progress=ticks.put if ticks else None,
                          evaluate=evaluate)


def run_experiment(base_params, algorithms, trials, episodes, workers=1, progress=True,
                   evaluate=None, executor='local', address=None):
    """
    Run every (algorithm, trial) pair; return the trial records in a fixed order.

    All algorithms share the parameters and the seeds: trial i of each algorithm sees the
    same disturbances, targets and noise stream, so they differ only in the projection.
    ``evaluate`` is passed to run_trial (each trial evaluates its own gains). ``executor``:
    'local' (``workers`` processes here) or 'ray' (module docstring).
    """
    if executor not in EXECUTORS:
        raise ValueError(f'executor must be one of {EXECUTORS}, got {executor!r}')
    jobs = [(dict(base_params, algorithm=alg), t) for alg in algorithms for t in range(trials)]
    total = len(jobs) * episodes
    bar = _bar(total, progress)
    if executor == 'ray':
        try:
            return ray_map(_job, [(p, t, episodes, None, evaluate) for p, t in jobs],
                           workers, address, lambda _: bar.update(episodes))
        finally:
            bar.close()
    if workers <= 1:
        try:
            records = [runner(p)(p, t, episodes, progress=bar.update, evaluate=evaluate)
                       for p, t in jobs]
        finally:
            bar.close()
        return records
    ctx = multiprocessing.get_context('spawn')
    with ctx.Manager() as manager, ProcessPoolExecutor(workers, mp_context=ctx) as pool:
        ticks = manager.Queue()
        stop = threading.Event()
        pump = threading.Thread(target=_pump, args=(ticks, bar, stop), daemon=True)
        pump.start()
        try:
            futures = {pool.submit(_job, p, t, episodes, ticks, evaluate): i
                       for i, (p, t) in enumerate(jobs)}
            records = [None] * len(jobs)
            for future in as_completed(futures):
                records[futures[future]] = future.result()
        finally:
            stop.set()
            pump.join(timeout=5)
            bar.close()
    return records


def untimed(records):
    """Return the records as canonical JSON text without their timing fields."""
    return json.dumps([{k: v for k, v in r.items() if k not in TIMING_FIELDS}
                       for r in records], sort_keys=True)


def _pump(ticks, bar, stop):
    while not stop.is_set():
        try:
            bar.update(ticks.get(timeout=0.2))
        except queue.Empty:
            continue
        except (EOFError, OSError):
            return


def _bar(total, enabled):
    from tqdm import tqdm
    return tqdm(total=total, unit='ep', desc='episodes', disable=not enabled, leave=False)


def summarise(records):
    """Per algorithm: falls, unsafe episodes, returns, final and deployed gains, speed."""
    out = {}
    for alg in dict.fromkeys(r['algorithm'] for r in records):
        rs = [r for r in records if r['algorithm'] == alg]
        returns = np.array([r['returns'] for r in rs])
        quarter = max(1, returns.shape[1] // 4)
        last = returns[:, -quarter:].mean(axis=1)
        falls = [int(sum(r['fell'])) for r in rs]
        unsafe = [int(sum(r['outside'])) for r in rs]
        out[alg] = {
            'trials': len(rs), 'episodes': int(returns.shape[1]), 'critic': rs[0].get('critic'),
            'falls': int(sum(falls)), 'trials_with_falls': int(sum(f > 0 for f in falls)),
            'unsafe_episodes': int(sum(unsafe)),
            'trials_leaving_region': int(sum(u > 0 for u in unsafe)),
            'mean_return_last_quarter': float(last.mean()),
            'std_return_last_quarter': float(last.std()),
            'mean_return_first_episode': float(returns[:, 0].mean()),
            'final_gains': [r['final_gains'] for r in rs],
            'final_gains_safe': [bool(r['final_gains_safe']) for r in rs],
            'all_final_gains_safe': bool(all(r['final_gains_safe'] for r in rs)),
            'steps_per_second': float(np.mean([r['steps_per_second'] for r in rs])),
            'plant_episodes': [r['plant_episodes'] for r in rs],
            'deployed_gains': [r['deployed_gains'] for r in rs],
            'all_deployed_gains_safe': bool(all(r['deployed_gains_safe'] for r in rs)),
            'deployment_tests': int(sum(len(r['deployments']) for r in rs)),
            'deployments': int(sum(d['deployed'] for r in rs for d in r['deployments'])),
            'trials_deployed': int(sum(any(d['deployed'] for d in r['deployments'])
                                       for r in rs)),
            'certification_falls': int(sum(r['certification_falls'] for r in rs)),
        }
    return out

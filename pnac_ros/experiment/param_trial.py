"""
One trial of parameter-space PNAC in-process (pnac_ros.core.param_space), algorithm 'pnac-ps'.

Every training episode runs fixed gains without exploration noise (the mean action K e: a
controller the learner does not own, or the deployed controller): pair k runs mu + s eps on
training episode 2k and mu - s eps on 2k + 1 (their own reset seeds, as on a robot, where
two episodes never start alike). The budget, the deployment tests (pnac_ros.experiment.
certify: the same plan, pairs and streams as action-space PNAC's) and the record are
run_trial's, so `pnac experiment` and bench/bench_peer.py compare the two side by side at
the same number of plant episodes.
"""

import time

import numpy as np
from pnac_ros.config.search_params import make_learner
from pnac_ros.config.seeding import action_rng, episode_seed
from pnac_ros.experiment.certify import Certifier
from pnac_ros.experiment.evaluate import run_counted
from pnac_ros.experiment.trial import evaluate_record, finish_record, Trial

__all__ = ['run_param_trial']


def run_param_trial(params, trial, episodes, progress=None, evaluate=None):
    """Spend `episodes` plant episodes; return the record (run_trial's layout)."""
    run = Trial(params, trial, agent=False)
    learner = make_learner(params, run.region, run.theta0)
    run.agent = learner             # what the deployment tests read and adjust
    # the deployed gains start as the initial gains, not the search's start (which the
    # kappa band may have moved off a face): no gains are deployed untested
    cert = Certifier(params, trial, run.theta0, episodes)
    rng = action_rng(params['seed'], trial)
    record = {'algorithm': params['algorithm'], 'critic': 'pairs', 'trial': trial,
              'seed': params['seed'], 'returns': [], 'fell': [], 'outside': [], 'gains': [],
              'iterates': []}
    pending, statuses, used, steps, start = None, [], 0, 0, time.perf_counter()
    try:
        for slot in cert.plan:
            if slot == 'test':
                mean = learner.theta
                if cert.test(run, used, len(record['returns'])) is not None:
                    used += 2 * cert.pairs
                    if not np.array_equal(learner.theta, mean):
                        pending = None      # the verdict moved the mean: a fresh pair
                    if progress is not None:
                        progress(2 * cert.pairs)
                continue
            k = len(record['returns'])
            record['iterates'].append(learner.theta.tolist())   # the mean, after k episodes
            if pending is None:
                theta, other = learner.ask(rng)
            else:
                theta, other = pending
            ret, fell, n = run_counted(run.env, run.spec, run.policy, theta,
                                       episode_seed(params['seed'], trial, k), None)
            used += 1
            steps += n
            record['returns'].append(float(ret))
            record['fell'].append(bool(fell))
            record['outside'].append(not run.region.contains(theta))
            record['gains'].append(theta.tolist())
            if pending is None:
                pending = (other, float(ret))
            else:
                status = learner.tell(pending[1], float(ret))
                if status is not None:
                    statuses.append(status)
                pending = None
            if progress is not None:
                progress(1)
        seconds = time.perf_counter() - start
    finally:
        run.close()
    finish_record(record, run.region, learner.theta, cert, used, steps, seconds, statuses)
    record['search_sigma'] = learner.sigma.tolist()
    if evaluate:
        record['evaluation'] = evaluate_record(params, record, evaluate)
    return record

"""
The random search of the safe region, its best point deployed through a certified test.

Uniform points are judged on one episode each; the best is deployed only through a
certified paired test against the initial gains, as PNAC's candidates are.

Budget (every plant episode counted, the same total as every other method's): of a trial's
E episodes, 2 P go to the certification (P pairs; default pairs_for(E) = E // 10, at least
2: the t bound needs two differences) and N = E - 2 P to the judged points.
  judged points  N points of {theta : A theta <= b} (the task's safe region) by hit-and-run
                 (pnac_ros.core.hit_and_run: from the initial gains when strictly inside,
                 else the Chebyshev centre; its default burn-in and thinning), drawn from
                 a generator of the trial's own (SeedSequence([seed, trial, STREAM, 0, 1]):
                 5 words or more, its third not 0 or 1, so no training stream, and no
                 spawn key, so no evaluation or certification stream of
                 pnac_ros.config.seeding). Point k runs the trial's training episode k,
                 the same reset seed and noise stream as every method's episode k; its
                 return is its one judgement.
  candidate      the judged point of the best single-episode return (a winner's curse:
                 one noisy episode each, hence the test).
  certification  P pairs, interleaved: pair i runs the candidate, then the initial gains,
                 on certification episode i of the trial (certification_seed and, with
                 the parameter certify_noise, certification_rng of pnac_ros.config.seeding:
                 the streams of PNAC's own deployment tests, pnac_ros.experiment.certify;
                 common random numbers). pnac_ros.core.deployment.CertifiedDeployment (one
                 planned test at level delta, margin 0) deploys the candidate when the
                 paired one-sided Student t lower bound on the mean difference is above
                 zero; else the initial gains stay deployed.
The record is laid out like run_trial's: 'returns' the N judged episodes, 'plant_episodes'
N + 2 P, 'deployed_gains', and 'deployments' (the certificate with 'at_episode' = N + 2 P,
the plant episodes used when it was decided, and both sides' returns).
"""

import time

import numpy as np
from peer.trials import _append, _record, FixedGains, params
from pnac_ros.core.deployment import CertifiedDeployment
from pnac_ros.core.hit_and_run import hit_and_run
from pnac_ros.experiment.certify import run_pairs
from pnac_ros.experiment.trial import Trial

METHOD = 'random-search'
STREAM = 0x52A5             # the random search's streams: SeedSequence([seed, trial, STREAM, ...])
DELTA = 0.05


def pairs_for(episodes):
    """Return the default certification pairs of a budget: episodes // 10, at least 2."""
    return max(2, episodes // 10)


def split(episodes, pairs=None):
    """Return (judged points N, pairs P) with N + 2 P = episodes; ValueError if N < 1."""
    pairs = pairs_for(episodes) if pairs is None else int(pairs)
    if pairs < 2 or episodes - 2 * pairs < 1:
        raise ValueError(f'random search: {episodes} episodes cannot hold {pairs} '
                         'certification pairs (at least 2) and one judged point')
    return episodes - 2 * pairs, pairs


def _stream(p, trial, *tail):
    """Return a generator of the random search's own: [seed, trial, STREAM, *tail, 1]."""
    entropy = [int(p['seed']), int(trial), STREAM, *map(int, tail), 1]
    return np.random.default_rng(np.random.SeedSequence(entropy))


def _judge(run, record, points):
    """Run point k on the trial's training episode k; return the returns."""
    for k, theta in enumerate(points):
        run.agent = FixedGains(theta)
        _append(record, run.episode(k), 0.0)
    return record['returns']


def run_random_search(task, trial, episodes, pairs=None, delta=DELTA):
    """Run the random search of `task`'s region for `episodes` plant episodes; its record."""
    n_points, pairs = split(episodes, pairs)
    run = Trial(params(task), trial)
    record = _record(METHOD, trial)
    try:
        region, theta0 = run.region, run.agent.theta.copy()
        start = time.perf_counter()
        inside = bool(np.all(region.A @ theta0 < region.b))
        points = hit_and_run(region.A, region.b, n_points, _stream(run.params, trial, 0),
                             start=theta0 if inside else None)
        seconds = time.perf_counter() - start
        returns = _judge(run, record, points)
        best = int(np.argmax(returns))
        cand, inc, falls = run_pairs(run, trial, 0, pairs, points[best], theta0)
        start = time.perf_counter()
        deployment = CertifiedDeployment(theta0, delta=delta, planned_tests=1)
        certificate = deployment.decide(points[best], cand, inc).as_dict()
        seconds += time.perf_counter() - start
    finally:
        run.close()
    record['learner_seconds'] = [seconds / n_points] * n_points
    record.update(final_gains=deployment.deployed.tolist(),
                  deployed_gains=deployment.deployed.tolist(),
                  candidate_gains=points[best].tolist(), candidate_index=best,
                  deployments=[dict(certificate, at_episode=n_points + 2 * pairs,
                                    training_episodes=n_points, candidate_returns=cand,
                                    deployed_returns=inc, restarted=False)],
                  certification_falls=falls, plant_episodes=n_points + 2 * pairs,
                  budget={'judged_points': n_points, 'pairs': pairs,
                          'certification_episodes': 2 * pairs, 'plant_episodes': episodes},
                  start='initial gains' if inside else 'Chebyshev centre')
    return record

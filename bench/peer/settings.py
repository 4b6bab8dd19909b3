"""
The peer comparison's tasks and SafeOpt's settings per variant.

bench/bench_peer.py's docstring gives the reason for each setting.

Every task with a SafeOpt variant (the uBot's grids, SafeOptSwarm on the arm's 24 gains and
the Panda's 14) follows one set of rules, measured at the initial gains over NOISE_EPISODES
blocks of `block` training episodes (trials.measure_initial: seeds no trial uses): fmin
twice the initial cost (2 x the mean return), prior mean the mean return, noise_var and
threshold from the standard deviation of a block's mean return, lengthscales a fifth of
each side of the box, beta 2, floor fmin - 2 prior standard deviations. The uBot's block
is one episode and its kernel variance 1 (prior knowledge); the arm's and the Panda's block
is the episodes per PNAC update (arm 5 reaches, Panda 1 episode) and their variance that of
the single episodes in the blocks.
"""

import math
import statistics

import numpy as np
from peer import trials
from pnac_ros.config.regions import load_safe_region
from scipy.optimize import linprog

POINTS = 100                       # grid points per side (SafeOpt on a grid)
NOISE_EPISODES = 10                # blocks measured at the initial gains
WIDE = [[0.0, 200.0], [0.0, 16.0]]  # safeopt-wide's box (uBot)
SWARM = 20                         # particles per swarm (SafeOptSwarm's default)
FALLBACK_BLOCK = 10                # arm reaches per SafeOpt block if arm.yaml gives none
TASKS = {
    'ubot': {'methods': ('pnac', 'pnac-ps', 'nac', 'safeopt', 'safeopt-region', 'safeopt-wide',
                         'random-search', 'initial'),
             'region': 'ubot_safe_region.yaml', 'seeds': 20, 'episodes': 100,
             'eval_episodes': 10, 'out': 'bench_peer'},
    'arm': {'methods': ('pnac', 'pnac-ps', 'nac', 'safeopt-swarm', 'random-search', 'initial'),
            'region': 'arm_safe_region.yaml', 'seeds': 10, 'episodes': 1000,
            'eval_episodes': 100, 'out': 'bench_peer_arm'},
    # the joint tasks (pnac_ros.config.tasks.TASK_FILES): config/panda.yaml with
    # config/panda_task.yaml; two_joint: config/joint.yaml with config/two_joint_task.yaml
    'panda': {'methods': ('pnac', 'pnac-ps', 'nac', 'safeopt-swarm', 'random-search', 'initial'),
              'region': 'panda_safe_region.yaml', 'seeds': 4, 'episodes': 200,
              'eval_episodes': 10, 'out': 'bench_peer_panda'},
    'two_joint': {'methods': ('pnac', 'pnac-ps', 'nac', 'random-search', 'initial'),
                  'region': 'two_joint_safe_region.yaml', 'seeds': 10, 'episodes': 100,
                  'eval_episodes': 10, 'out': 'bench_peer_two_joint'},
}
SWARM_TASKS = ('arm', 'panda')     # SafeOptSwarm (no grid: 24 and 14 gains)
FILE_METHODS = ('pnac', 'pnac-ps', 'nac', 'random-search', 'initial')


def task_entry(task):
    """
    Return the TASKS entry of `task`: a name of TASKS, or a joint task file (its path).

    A task file (--task-file: a robot of the user's) runs with config/joint.yaml and the
    region its `task.safe_region` names, 4 seeds x 150 episodes, 10 held out, no SafeOpt.
    """
    if task in TASKS:
        return TASKS[task]
    from pathlib import Path
    from pnac_ros.config.tasks import task_spec
    spec = task_spec(trials.params(task))
    return {'methods': FILE_METHODS, 'region': spec.safe_region_file, 'seeds': 4,
            'episodes': 150, 'eval_episodes': 10, 'out': f'bench_peer_{Path(task).stem}'}


def region_box(region):
    """Return [[lo, hi], ...]: the smallest box holding the safe region (one LP per side)."""
    box = []
    for i in range(region.n):
        c = np.zeros(region.n)
        c[i] = 1.0
        ends = [linprog(s * c, A_ub=region.A, b_ub=region.b, bounds=(None, None),
                        method='highs') for s in (1.0, -1.0)]
        if not all(end.success for end in ends):
            raise RuntimeError(f'{region.source}: no bounding box along {region.gain_names[i]}')
        box.append([float(end.x[i]) for end in ends])
    return box


def block_size(task):
    """
    Return the episodes per SafeOpt block: 1 on the uBot, else the episodes per PNAC update.

    The arm's PNAC (config/arm.yaml) updates once per update_episodes reaches when
    update_every is 0, else once per update_every steps, i.e. update_every / steps per
    reach reaches; FALLBACK_BLOCK if that is not a whole number (or, on a joint task,
    whenever update_every is set; the Panda's config/panda.yaml updates every episode).
    """
    if task == 'ubot':
        return 1
    p = trials.params(task, 'pnac')
    if p['update_every'] == 0:
        return p['update_episodes']
    if task != 'arm':
        return FALLBACK_BLOCK
    from pnac_ros.sims.arm import ARM
    whole = p['update_every'] % ARM.steps == 0
    return p['update_every'] // ARM.steps if whole else FALLBACK_BLOCK


def measure(task, block):
    """Return the initial gains' returns: single episodes, block means, mean, block std."""
    returns = trials.measure_initial(task, NOISE_EPISODES * block)
    blocks = [statistics.mean(returns[i:i + block]) for i in range(0, len(returns), block)]
    return returns, blocks, statistics.mean(blocks), statistics.stdev(blocks)


def safeopt_settings(task):
    """
    Return SafeOpt's settings per variant of `task`, and the initial gains' measurement.

    A task without a SafeOpt variant (two_joint) gets no settings, only the measurement.
    """
    region, _ = load_safe_region(task_entry(task)['region'])
    block = block_size(task)
    returns, blocks, mean, std = measure(task, block)
    variance = 1.0 if task == 'ubot' else statistics.variance(returns)
    common = {'points': POINTS, 'beta': 2.0, 'variance': variance, 'noise_var': std ** 2,
              'threshold': std, 'mean': mean, 'fmin': 2.0 * mean,
              'floor': 2.0 * mean - 2.0 * math.sqrt(variance), 'block': block}
    box = region_box(region)
    if task == 'ubot':
        domains = {'safeopt': {'bounds': box},
                   'safeopt-region': {'bounds': box, 'inside': region.matrix().tolist()},
                   'safeopt-wide': {'bounds': WIDE}}
    elif task in SWARM_TASKS:
        domains = {'safeopt-swarm': {'bounds': box, 'swarm': SWARM}}
    else:
        return {}, {'mean': mean, 'std': std, 'episodes': NOISE_EPISODES, 'block': block,
                    'blocks': blocks}
    variants = {method: dict(common, **domain,
                             lengthscales=[0.2 * (hi - lo) for lo, hi in domain['bounds']])
                for method, domain in domains.items()}
    initial = {'mean': mean, 'std': std, 'episodes': NOISE_EPISODES, 'block': block,
               'episode_std': statistics.stdev(returns) if len(returns) > 1 else None,
               'blocks': blocks}
    return variants, initial

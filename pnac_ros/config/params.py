"""
The run's parameters: one table of names, types, ranges and meanings, read from ROS YAML.

Parameter files are ROS 2 parameter YAML (``node: {ros__parameters: {...}}``, loadable with
``--ros-args --params-file``). The in-process experiment runner reads the same files, merging
the ``/**`` section (shared by every node) with the ``learner`` and ``controller`` sections,
so a run in-process and a run through the ROS graph use identical settings.
"""

from collections.abc import Iterable, Mapping
import os
from typing import Any

from pnac_ros.config.deployment_params import DEPLOYMENT_PARAMETERS
from pnac_ros.config.parameter import Parameter
from pnac_ros.config.regions import ConfigError, load_yaml
from pnac_ros.config.search_params import SEARCH_PARAMETERS
from pnac_ros.config.tasks import NAMES as TASK_NAMES
from pnac_ros.core import (AgentConfig, CRITICS, NORMALISATIONS, SOLVERS, VARIANTS,
                           W_AFTER_UPDATE)

__all__ = ['PARAMETERS', 'Parameter', 'agent_config', 'load_parameters', 'ALGORITHMS']

ALGORITHMS = tuple(VARIANTS) + ('pnac-ps',)     # pnac-ps: pnac_ros.core.param_space


PARAMETERS = {
    'task': Parameter('ubot', 'the task: built in (ubot, arm), a shipped task file by name '
                      '(panda, two_joint) or file (task_file)', choices=TASK_NAMES),
    'task_file': Parameter('', 'a joint task file (a path or a name in config/); when set it '
                           'is the task and task is only its label'),
    'algorithm': Parameter('pnac', 'pnac (G-norm projection), pnac-e (Euclidean), nac (none) '
                           'or pnac-ps (parameter-space exploration: fixed gains per '
                           'episode, no noise in the commands)',
                           choices=ALGORITHMS),
    'seed': Parameter(0, 'seed of the disturbances, targets and exploration noise', 0, 2**31),
    'safe_region_file': Parameter('', 'safe-region YAML (a path or a name in config/); '
                                  'empty: the task default'),
    'sigma': Parameter(1.0, 'exploration standard deviation of each action', 1e-9),
    'critic': Parameter('npg', 'natural-gradient critic: sarsa (NAC-Sarsa), enac (episodic '
                        'NAC), lstd (NAC-LSTD-Q), npg (per-step natural policy gradient)',
                        choices=CRITICS),
    'gamma': Parameter(0.99, 'discount: sarsa gamma^t weighting (unbiased), enac of the '
                       'summed score and return, lstd of the TD target, npg only inside the '
                       'reward-to-go', 0.0, 1.0),
    'lambda': Parameter(1.0, 'eligibility-trace decay of the sarsa and lstd critics', 0.0,
                        1.0),
    'unbiased': Parameter(True, 'unbiased discounted NAC-Sarsa (gamma^t weighting)'),
    'critic_alpha': Parameter(0.01, 'critic step size alpha_0', 1e-12, 10.0),
    'critic_alpha_tau': Parameter(0.0, 'critic step decay: alpha_0 / (1 + k / tau); 0 = none',
                                  0.0),
    'actor_alpha': Parameter(0.1, 'actor step size alpha_0 of theta + alpha w', 1e-12, 1e6),
    'actor_alpha_tau': Parameter(0.0, 'actor step decay over policy updates; 0 = none', 0.0),
    'normalise': Parameter('none', 'normalisation of w before the step',
                           choices=NORMALISATIONS),
    'update_every': Parameter(0, 'policy update every N steps (sarsa only); 0 = at episode '
                              'ends, every update_episodes episodes', 0),
    'update_episodes': Parameter(1, 'episodes per policy update (with update_every 0)', 1),
    'window': Parameter(0, 'enac: episodes in the regression window; 0 = n + 1', 0),
    'forgetting': Parameter(1.0, 'enac: weight factor per episode of age; lstd: factor on '
                            'its statistics after each actor step', 0.0, 1.0),
    'ridge': Parameter(1e-6, 'relative ridge of the least-squares solves (enac, lstd, npg)',
                       0.0, 1e6),
    'settle_angle': Parameter(0.0, 'degrees: step only when successive w agree to within '
                              'this angle; 0 = always step', 0.0, 180.0),
    'trust_region': Parameter(0.0, 'largest G-length of an actor step; 0 = no cap', 0.0),
    'kl_episode': Parameter(0.0, 'largest KL between successive policies summed over an '
                            'episode (G-length sqrt(2 kl / T), T steps per episode); 0 = no '
                            'cap', 0.0, 1e6),
    'significance': Parameter(0.0, 'sign-flip p-value of the estimate at which its step is 0 '
                              '(full at a quarter of it; episodic critics); 0 = off', 0.0, 1.0),
    'solver': Parameter('auto', "the projection's QP solver: daqp (small dense), osqp, or "
                        'auto (daqp up to 64 gains and 512 rows, else osqp; osqp answers '
                        'when daqp fails)', choices=SOLVERS),
    'warmup_episodes': Parameter(0, 'episodes of critic learning before the first update', 0),
    'w_after_update': Parameter('keep', 'what happens to w after an actor step',
                                choices=W_AFTER_UPDATE),
    'w_decay': Parameter(0.5, 'factor for w_after_update = decay', 0.0, 1.0),
    'fisher_beta': Parameter(1.0, 'G_0 = beta I', 1e-12),
    'fisher_mu': Parameter(0.01, 'Fisher running-average step mu_0', 1e-12, 1.0),
    'fisher_mu_tau': Parameter(0.0, 'Fisher step decay; 0 = none', 0.0),
    'fisher_closed_form': Parameter(False, 'closed-form Fisher of the Gaussian linear policy'),
    'reward_bound': Parameter(0.0, 'largest |reward| of a transition the learner admits; 0 = '
                              'auto: bound_multiple x the largest admitted so far (>= 1)',
                              0.0, 1e300),
    'feature_bound': Parameter(0.0, 'largest |entry| of the features and action the learner '
                               'admits; 0 = auto, as reward_bound', 0.0, 1e300),
    'bound_multiple': Parameter(1e6, 'multiple of the data scale for the automatic bounds',
                                1.0, 1e300),
    'state_bound': Parameter(1e12, 'largest entry of a learner state after an update (per '
                             'accumulated step for the least-squares sums); above it the '
                             'update is undone', 1e-12, 1e300),
    'numerics_error_after': Parameter(5, 'rejected transitions or updates in a row after '
                                      'which the learner reports ERROR (WARN before)', 1),
    'episodes': Parameter(100, 'episodes to run', 1),
    # Node parameters of the ROS graph (pnac_ros.nodes); the in-process runner ignores them.
    'trial': Parameter(0, 'trial index: with seed, selects the episode seeds and the noise',
                       0, 2**31),
    'gate': Parameter(True, 'controller: apply only gains inside the safe region (false: '
                      'no gate, needed for nac)'),
    'real_time': Parameter(False, 'simulator: wall-clock control rate with zero-order hold '
                           'instead of lock-step'),
    'wait_for_nodes': Parameter(['controller', 'learner'], 'simulator: nodes whose '
                                '/pnac/step subscriptions must be matched before it starts'),
    'controller_node': Parameter('controller', 'learner: node whose sigma parameter it uses'),
    'gains_readers': Parameter(['controller'], 'learner: nodes whose /pnac/gains '
                               'subscriptions must be matched before its first gains go out'),
    'tuner_search': Parameter('pnac-ps', 'param_tuner: pnac-ps (parameter-space PNAC with '
                              'deployment tests) or random (the random search of the region '
                              'at the same budget: pnac_ros.core.random_schedule)',
                              choices=('pnac-ps', 'random')),
    'evaluate_episodes': Parameter(0, 'param_tuner: after the budget, this many held-out pairs '
                                   'of episodes (initial, deployed gains) for the evaluation '
                                   'in the summary; none when the deployed gains are the '
                                   'initial ones', 0, 100000),
    'wait_for_recorder': Parameter(False, 'param_tuner: read and set nothing before a node '
                                   'named recorder reads its requests and read-backs (the '
                                   'bag must hold the first)'),
    'summary_file': Parameter('', 'param_tuner: JSON file written at the end (returns, gains, '
                              'certificates, deployed gains); empty: none'),
    'real_time_factor': Parameter(1.0, 'plant: simulated seconds per wall-clock second; 0 = '
                                  'as fast as it can', 0.0, 1000.0),
    'clock_period': Parameter(-1.0, 'simulator: sim seconds between /clock messages; 0 = '
                              'every control step; -1 = every control step in real time, '
                              'every 0.1 s of sim time in lock-step', -1.0, 3600.0),
    'thread_priority': Parameter(0, 'simulator, controller: SCHED_FIFO priority of the '
                                 'process (1-99; as ros2_control); 0 = the normal scheduler; '
                                 'refused (no permission) = a warning and the normal one',
                                 0, 99),
    'lock_memory': Parameter(False, 'simulator, controller: lock the process in RAM (mlockall, '
                             'no page faults in the loop); refused = a warning'),
    'start_timeout': Parameter(30.0, 'seconds to wait for the other nodes at startup', 0.1,
                               3600.0),
    'step_timeout': Parameter(10.0, 'lock-step: seconds to wait for a command or for the '
                              'applied gains after an episode', 0.1, 3600.0),
    'state_repeat': Parameter(1.0, 'simulator, lock-step: seconds after which a state whose '
                              'command has not come is published again (a sample lost on a '
                              'flooded, busy machine); 0 = never', 0.0, 3600.0),
    'checkpoint_file': Parameter('', 'learner: checkpoint written atomically after every '
                                 'episode and resumed from at startup; empty: none'),
    'state_timeout': Parameter(1.0, 'controller: seconds without a valid state before it '
                               'outputs safe_command', 0.001, 3600.0),
    'safe_command': Parameter([0.0], 'controller: the command when the state stream stops or '
                              'is not finite (one value for every action, or one each)'),
    'learner_timeout': Parameter(10.0, 'controller: seconds without a /pnac/gains publisher '
                                 'before its status goes STALE (WARN before)', 0.001, 3600.0),
    'max_gains_rate': Parameter(20.0, 'controller: gains messages per second above which '
                                'they are rejected', 0.001, 1e6),
    'gains_key_file': Parameter('', 'simulator, controller, learner, recorder: key file '
                                '(hex, mode 0600) of the HMAC-SHA256 codes on the loop: '
                                "gains, states, commands, applied gains, the recorder's "
                                'acknowledgements; empty: authentication off'),
    'run_id': Parameter('', 'every node: the run id in every authentication code of the run '
                        '(pnac_ros.config.run_binding; with the task and region digests): a '
                        'message of another run does not verify under a reused key; bringup '
                        'draws one per run; empty: codes bind only the task and region'),
    'state_file': Parameter('', 'controller: file (JSON, written atomically off the control '
                            'path) of the sequence number of the last gains applied, read at '
                            'start: a restarted controller refuses every gains message not '
                            'newer than the last it applied; empty: none (a restarted one '
                            'accepts a message captured before the restart, once)'),
    'fast_cdr': Parameter(True, 'simulator, controller, learner: read /pnac/step and '
                          '/pnac/command from their serialized bytes (pnac_ros.wire.'
                          'serialized); false: every message through rclpy'),
    'bag': Parameter('', 'recorder: the MCAP file to write (it must not exist yet)'),
    'record_topics': Parameter(['/clock', '/joint_states', '/diagnostics', '/pnac/step',
                                '/pnac/command', '/pnac/gains', '/pnac/applied_gains',
                                '/pnac/safe_region', '/pnac/operator', '/pnac/deployment',
                                '/pnac/deployment_certificate', '/pnac/recorded',
                                '/parameter_events'],
                               "recorder: topics to record, besides the graph's own "
                               '(pnac_ros.wire.topics); no other topic is recorded'),
    'params_file': Parameter('', 'recorder: the parameter file the run uses (empty: the '
                             '--params-file of its command line)'),
    'diagnostics_period': Parameter(1.0, 'seconds (wall clock) between /diagnostics reports',
                                    0.05, 60.0),
    **DEPLOYMENT_PARAMETERS,
    **SEARCH_PARAMETERS,
}


def _schedule(alpha: float, tau: float) -> float | dict[str, Any]:
    return alpha if tau == 0.0 else {'kind': 'decaying', 'alpha_0': alpha, 'tau': tau}


def agent_config(p: Mapping[str, Any]) -> AgentConfig:
    """Build the core AgentConfig from a validated parameter dict (action-space PNAC)."""
    if p['algorithm'] == 'pnac-ps':
        raise ConfigError('algorithm pnac-ps explores in parameter space '
                          '(pnac_ros.core.param_space): it has no action-space agent')
    return AgentConfig(
        critic=p['critic'], gamma=p['gamma'], lam=p['lambda'], unbiased=p['unbiased'],
        variant=p['algorithm'], update_episodes=p['update_episodes'], window=p['window'],
        forgetting=p['forgetting'], ridge=p['ridge'], settle_angle=p['settle_angle'],
        trust_region=p['trust_region'], kl_episode=p['kl_episode'],
        significance=p['significance'], solver=p['solver'],
        critic_alpha=_schedule(p['critic_alpha'], p['critic_alpha_tau']),
        actor_alpha=_schedule(p['actor_alpha'], p['actor_alpha_tau']),
        normalise=p['normalise'],
        update_every='episode' if p['update_every'] == 0 else p['update_every'],
        warmup_episodes=p['warmup_episodes'], w_after_update=p['w_after_update'],
        w_decay=p['w_decay'], fisher_beta=p['fisher_beta'],
        fisher_mu=_schedule(p['fisher_mu'], p['fisher_mu_tau']),
        fisher_closed_form=p['fisher_closed_form'], reward_bound=p['reward_bound'],
        feature_bound=p['feature_bound'], bound_multiple=p['bound_multiple'],
        state_bound=p['state_bound'], numerics_error_after=p['numerics_error_after'])


def load_parameters(name: str | os.PathLike[str], nodes: Iterable[str] = ('learner', 'controller'),
                    overrides: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """
    Read a ROS parameter YAML file and return the validated parameters of `nodes`.

    Sections are merged in order: ``/**`` first, then each node's. Unknown names are
    errors (a typo must not silently fall back to a default). ``overrides`` (e.g. from
    the command line) win over the file.
    """
    path, data = load_yaml(name)
    if not isinstance(data, dict):
        raise ConfigError(f'{path}: expected node sections with ros__parameters')
    merged: dict[str, tuple[Any, str]] = {}
    for section in ('/**',) + tuple(nodes):
        if section not in data:
            continue
        body = data[section]
        if not isinstance(body, dict) or not isinstance(body.get('ros__parameters'), dict):
            raise ConfigError(f'{path}: {section}: expected a ros__parameters mapping')
        merged.update({k: (v, f'{path}: {section}.ros__parameters')
                       for k, v in body['ros__parameters'].items()})
    for key, value in (overrides or {}).items():
        if value is not None:
            merged[key] = (value, 'command line')
    out = {k: spec.default for k, spec in PARAMETERS.items()}
    for key, (value, where) in merged.items():
        if key not in PARAMETERS:
            raise ConfigError(f'{where}: {key}: unknown parameter')
        out[key] = PARAMETERS[key].check(key, value, where)
    out['_file'] = str(path)
    return out

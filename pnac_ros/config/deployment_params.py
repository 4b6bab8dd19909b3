"""
The certified deployment's parameters (pnac_ros.core.deployment; docs/tuning.md).

Every episode of a test is a plant episode: ``episodes`` is the whole budget, training and
test episodes together.
"""

from pnac_ros.config.parameter import Parameter

__all__ = ['DEPLOYMENT_PARAMETERS']

DEPLOYMENT_PARAMETERS = {
    'certify_pairs': Parameter(8, 'learner: paired episodes (candidate, deployed gains) of a '
                               'deployment test, 2 plant episodes each; 0 = no tests (the '
                               'deployed gains stay the initial ones)', 0, 10000),
    'certify_every': Parameter(40, 'learner: training episodes between deployment tests; '
                               'a last test always closes the run; 0 = that one only', 0),
    'certify_delta': Parameter(0.05, 'learner: probability that any deployment of the run is '
                               'wrong (Bonferroni over the planned tests)', 1e-9, 0.5),
    'certify_margin': Parameter(0.0, 'learner: improvement of the mean return a candidate '
                                "must beat with confidence (the task's return units)", 0.0),
    'certify_shrink': Parameter(0.5, "learner: factor on the actor's steps after a refused "
                                'candidate (divided by it again, up to 1, after a deployed '
                                'one); 1 = steps not changed by the tests', 1e-3, 1.0),
    'certify_noise': Parameter(True, 'learner: test episodes with the training exploration '
                               'noise (false: the mean action, as deployed)'),
}

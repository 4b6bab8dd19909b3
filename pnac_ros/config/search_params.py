"""
The parameter-space learner's parameters (algorithm pnac-ps; pnac_ros.core.param_space).

Its deployment tests are the certify_* parameters (pnac_ros.config.deployment_params), as
for action-space PNAC.
"""

from collections.abc import Mapping
from typing import Any

from pnac_ros.config.parameter import Parameter
from pnac_ros.core.array_types import ArrayLike
from pnac_ros.core.param_space import ParameterSpacePNAC, region_sigma
from pnac_ros.core.safe_region import SafeRegion

__all__ = ['make_learner', 'SEARCH_PARAMETERS']

SEARCH_PARAMETERS = {
    'search_fraction': Parameter(0.1, 'pnac-ps: standard deviation of each gain in the search '
                                 "distribution, as a fraction of the region's chord through "
                                 'the initial gains along that gain', 1e-6, 1.0),
    'search_kl': Parameter(4.0, 'pnac-ps: KL between successive search distributions per '
                           'step (a step of Sigma^-1-length sqrt(2 kl): 4 moves the mean '
                           'about three standard deviations)', 1e-6, 1e3),
    'search_pairs': Parameter(2, 'pnac-ps: symmetric pairs (2 plant episodes each) per step '
                              'of the mean', 1, 10000),
    'search_kappa': Parameter(1.0, 'pnac-ps: standard deviations of the search distribution '
                              'the mean keeps from every face of the region', 0.0, 10.0),
    'search_face_shrink': Parameter(0.7, 'pnac-ps: factor on the search deviations of the '
                                    'gains in the faces a projected step leaves the mean on '
                                    '(it can come closer to them); 1 = off', 1e-3, 1.0),
    'search_sigma_floor': Parameter(0.1, 'pnac-ps: the smallest search deviation, as a '
                                    'fraction of its start (search_face_shrink)', 1e-3, 1.0),
    'search_significance': Parameter(0.0, 'pnac-ps: sign-flip p-value of a batch of pairs at '
                                     'which its step is 0 (full at a quarter of it; needs '
                                     'search_pairs >= 4 to step at all); 0 = off', 0.0, 1.0),
}


def make_learner(params: Mapping[str, Any], region: SafeRegion,
                 theta0: ArrayLike) -> ParameterSpacePNAC:
    """Return the ParameterSpacePNAC of a run's parameters (the search_* parameters)."""
    sigma = region_sigma(region.A, region.b, theta0, params['search_fraction'])
    return ParameterSpacePNAC(theta0, region.A, region.b, sigma, kl=params['search_kl'],
                              pairs=params['search_pairs'], kappa=params['search_kappa'],
                              significance=params['search_significance'],
                              face_shrink=params['search_face_shrink'],
                              sigma_floor=params['search_sigma_floor'])

"""The paper's mathematics, free of ROS and of any simulator (numpy, scipy, osqp only)."""

from pnac_ros.core.actor import Actor, ActorStep, NORMALISATIONS, VARIANTS
from pnac_ros.core.agent import NACAgent, STATUSES
from pnac_ros.core.agent_config import AgentConfig
from pnac_ros.core.critic import SarsaCritic, W_AFTER_UPDATE
from pnac_ros.core.critics import CRITICS, Estimate, make_critic
from pnac_ros.core.episode import Episode, EpisodeBuffer
from pnac_ros.core.fisher import FisherEstimate
from pnac_ros.core.interior import chebyshev_centre, InfeasibleRegionError
from pnac_ros.core.numerics import Door, Numerics, NumericsError
from pnac_ros.core.plain_projection import project
from pnac_ros.core.policy import GaussianLinearPolicy
from pnac_ros.core.projection import (check_metric, ProjectionCertificate, ProjectionError,
                                      Projector)
from pnac_ros.core.qp_solvers import SOLVERS
from pnac_ros.core.safe_region import SafeRegion, SafeRegionBuilder, SafeRegionError
from pnac_ros.core.schedules import as_schedule, ConstantSchedule, DecayingSchedule, Schedule

__all__ = [
    'Actor', 'ActorStep', 'AgentConfig', 'as_schedule', 'chebyshev_centre', 'check_metric',
    'ConstantSchedule', 'CRITICS', 'DecayingSchedule', 'Door', 'Episode', 'EpisodeBuffer',
    'Estimate', 'FisherEstimate', 'GaussianLinearPolicy', 'InfeasibleRegionError',
    'make_critic', 'NACAgent', 'NORMALISATIONS', 'Numerics', 'NumericsError', 'project',
    'ProjectionCertificate', 'ProjectionError', 'Projector', 'SafeRegion', 'SafeRegionBuilder',
    'SafeRegionError', 'Schedule', 'SarsaCritic', 'SOLVERS', 'STATUSES', 'VARIANTS',
    'W_AFTER_UPDATE',
]

"""
One loader of a run's configuration: (task spec, safe region, initial gains) of its parameters.

Every node, the bag tools and bringup load the task and its region through ``load_region``,
so they agree on the gains' names and order. No ROS and no simulator here: a task from a
task file is read without its simulator, a built-in task imports its module in pnac_ros.sims.
"""

from collections.abc import Mapping
from typing import Any

from pnac_ros.config.regions import ConfigError, load_safe_region
from pnac_ros.config.task_spec import TaskSpec
from pnac_ros.config.tasks import task_spec
from pnac_ros.core import SafeRegion
from pnac_ros.core.array_types import FloatArray

__all__ = ['load_region']


def load_region(p: Mapping[str, Any]) -> tuple[TaskSpec, SafeRegion, FloatArray]:
    """Return (task spec, safe region, initial gains (n,)) for validated parameters `p`."""
    try:
        spec = task_spec(p)
    except ValueError as exc:
        raise ConfigError(str(exc)) from None
    region, theta0 = load_safe_region(p['safe_region_file'] or spec.safe_region_file)
    if theta0 is None:
        raise ConfigError(f'{region.source}: safe_region.initial_gains is required')
    if region.gain_names != list(spec.gain_names):
        raise ConfigError(f'{region.source}: gains {region.gain_names} do not match task '
                          f'{spec.name} gains {list(spec.gain_names)}')
    return spec, region, theta0

"""The TaskSpec of a simulated task (defined in pnac_ros.task_spec, below the simulators)."""

from pnac_ros.task_spec import TaskSpec

__all__ = ['TaskSpec']

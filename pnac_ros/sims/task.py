"""The TaskSpec of a simulated task (defined in pnac_ros.config.task_spec, below sims)."""

from pnac_ros.config.task_spec import TaskSpec

__all__ = ['TaskSpec']

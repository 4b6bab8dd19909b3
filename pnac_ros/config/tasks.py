"""
The task registry: task names used on the command line and in parameter files.

A task is built in (its simulator and features in pnac_ros.sims) or a joint task file
(pnac_ros.config.task_file): the shipped ones by name (``panda``), any other through the
parameter ``task_file``, which, when set, is the task (``task`` is then only its label).
"""

from collections.abc import Mapping
import importlib
from typing import Any, TYPE_CHECKING

if TYPE_CHECKING:       # for the checker only: the registry imports nothing more than before
    from pnac_ros.config.task_spec import TaskSpec

__all__ = ['TASK_FILES', 'TASKS', 'default_params', 'get_task', 'task_spec']

# name -> (module, TaskSpec attribute); no simulator is imported to read a spec.
TASKS = {
    'ubot': ('pnac_ros.config.builtin_tasks', 'UBOT_TASK'),
    'arm': ('pnac_ros.config.builtin_tasks', 'ARM_TASK'),
}
# name -> task file in config/ (no simulator module is imported to read one)
TASK_FILES = {'panda': 'panda_task.yaml', 'two_joint': 'two_joint_task.yaml'}
NAMES = tuple(TASKS) + tuple(TASK_FILES) + ('file',)


def get_task(name: str) -> 'TaskSpec':
    """Return the TaskSpec of a task name, or raise ValueError listing the known names."""
    if name in TASK_FILES:
        from pnac_ros.config.task_file import load_task_file
        return load_task_file(TASK_FILES[name]).spec()
    if name not in TASKS:
        raise ValueError(f'unknown task {name!r}; known tasks: '
                         f'{", ".join(sorted(TASKS) + sorted(TASK_FILES))}')
    module, attribute = TASKS[name]
    spec: TaskSpec = getattr(importlib.import_module(module), attribute)
    return spec


def task_spec(p: Mapping[str, Any]) -> 'TaskSpec':
    """Return the TaskSpec of a run's parameters: its task_file if set, else its task."""
    if p.get('task_file'):
        from pnac_ros.config.task_file import load_task_file
        return load_task_file(p['task_file']).spec()
    if p['task'] == 'file':
        raise ValueError('task: file needs the parameter task_file (the joint task file)')
    return get_task(p['task'])


def default_params(task: str | None = None, task_file: str | None = None) -> str:
    """Return the parameter file of a task: config/TASK.yaml, config/joint.yaml for files."""
    if task_file:
        return 'joint.yaml'
    if task in TASK_FILES:
        from pnac_ros.config.regions import ConfigError, config_path
        try:
            config_path(f'{task}.yaml')
        except ConfigError:
            return 'joint.yaml'
    return f'{task}.yaml'

"""
The configuration layer: a run's parameters, tasks and safe regions, read from files.

``params`` (the one parameter table), ``regions`` (safe regions from YAML), ``tasks``
(names, shipped task files), ``task_spec`` (what nodes know of a task), ``builtin_tasks``,
``task_file`` (joint tasks from YAML), ``joint_region`` (per-joint region design),
``seeding`` and ``run_config`` (the one loader of a run's task, region and initial gains).
No rclpy and no simulator here.
"""

"""
Run independent calls as Ray tasks: the executor of `pnac experiment` and of the peer benchmark.

One function, ``ray_map``: each call ``fn(*args)`` becomes a task of one CPU with no
retries (a trial is deterministic: a failure is a bug to see, not to hide), on a local Ray
instance of ``workers`` CPUs that it starts and stops, on the cluster at ``address``, or on
the instance this process already joined. Results come back in the calls' order, whatever
order the tasks finish in; ``on_result`` sees each as it arrives (a progress bar). rclpy
never reaches a worker: the callers' functions import only the ROS-free layers.
"""

__all__ = ['ray_map']


def _ray():
    try:
        import ray
    except ImportError:
        raise RuntimeError('--executor ray needs the ray package (pip install -r '
                           'requirements-ray.txt)') from None
    return ray


def ray_map(fn, calls, workers=1, address=None, on_result=None, env_vars=None):
    """
    Return [fn(*args) for args in calls], each call a Ray task (see the module docstring).

    ``env_vars`` are set in the workers of an instance started here or joined at
    ``address`` (for example PYTHONPATH for modules outside the installed package).
    """
    ray = _ray()
    own = not ray.is_initialized()
    if own:
        options = {'include_dashboard': False, 'log_to_driver': False}
        if env_vars:
            options['runtime_env'] = {'env_vars': dict(env_vars)}
        try:
            if address:
                ray.init(address=address, **options)
            else:
                ray.init(num_cpus=workers, **options)
        except Exception as exc:            # noqa: B902 - Ray raises plain Exceptions here
            ray.shutdown()                  # what it started before it gave up
            target = f'the Ray cluster at {address}' if address else 'a local Ray instance'
            raise RuntimeError(f'--executor ray: {target} did not start: {exc}') from exc
    try:
        task = ray.remote(num_cpus=1, max_retries=0)(fn)
        refs = [task.remote(*args) for args in calls]
        where = {ref: i for i, ref in enumerate(refs)}
        results, pending = [None] * len(refs), list(refs)
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            for ref in done:
                results[where[ref]] = ray.get(ref)
                if on_result is not None:
                    on_result(results[where[ref]])
        return results
    finally:
        if own:
            ray.shutdown()

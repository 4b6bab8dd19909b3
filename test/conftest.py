"""Shared test configuration: deterministic hypothesis runs and isolated ROS graphs."""

import os
import tempfile

from hypothesis import HealthCheck, settings
import pytest

# Property-based tests are deterministic: the same examples on every run and machine.
settings.register_profile('pnac', derandomize=True, deadline=None, print_blob=True,
                          suppress_health_check=[HealthCheck.too_slow])
settings.load_profile('pnac')

# Any ROS entity a test creates stays on this machine and on this run's own domain.
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('ROS_DOMAIN_ID', str(1 + os.getpid() % 100))
os.environ.setdefault('ROS_LOG_DIR', os.path.join(tempfile.gettempdir(), 'pnac_ros_test_logs'))


@pytest.fixture(scope='session', autouse=True)
def session_domain():
    """
    Reserve this pytest process's default ROS domain for the whole session.

    Tests without a domain of their own (ros_domain) use it; reserved, it is never one that
    a parallel worker (make test runs two) has reserved for a test of its own.
    """
    from domain_coordinator import domain_id
    with domain_id(_DomainSelector()) as domain:
        os.environ['ROS_DOMAIN_ID'] = str(domain)
        yield domain


@pytest.fixture
def ros_domain():
    """Reserve a ROS domain id for one test (domain_coordinator) and set ROS_DOMAIN_ID."""
    from domain_coordinator import domain_id
    selector = _DomainSelector()
    with domain_id(selector) as domain:
        saved = os.environ.get('ROS_DOMAIN_ID')
        os.environ['ROS_DOMAIN_ID'] = str(domain)
        try:
            yield domain
        finally:
            if saved is None:
                del os.environ['ROS_DOMAIN_ID']
            else:
                os.environ['ROS_DOMAIN_ID'] = saved


class _DomainSelector:
    """Domain ids 1..100, starting at a per-process offset and moving on between tests."""

    _next = os.getpid() % 100

    def __call__(self):
        _DomainSelector._next += 1
        return _DomainSelector._next % 100 + 1


@pytest.fixture
def ros_env(ros_domain, tmp_path):
    """Return the environment for ROS subprocesses of this test (its domain, local only)."""
    logs = tmp_path / 'ros_logs'
    logs.mkdir()
    return dict(os.environ, ROS_DOMAIN_ID=str(ros_domain), ROS_LOG_DIR=str(logs),
                ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', PYTHONUNBUFFERED='1',
                RCUTILS_COLORIZED_OUTPUT='0')


@pytest.fixture
def ros_context(ros_domain):
    """Yield an initialised rclpy Context of this test's domain; shut it down afterwards."""
    import rclpy
    from rclpy.context import Context
    context = Context()
    rclpy.init(args=[], context=context, domain_id=ros_domain)
    try:
        yield context
    finally:
        rclpy.try_shutdown(context=context)

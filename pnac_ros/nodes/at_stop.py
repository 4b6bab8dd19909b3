"""
A node's last acts at the stop (the final safe command, flushing its last messages).

A last act that fails is reported, never hidden: at WARN when the node's context is shut
down already (a second signal, a test's context: nothing can be sent any more, which is
expected), at ERROR otherwise (a fault in the stop path itself). It never raises, so the
node is still destroyed and its other last acts still run.
"""

__all__ = ['at_stop']


def at_stop(node, what, act):
    """Run `act()`; return True if it returned without raising, else report `what` failed."""
    try:
        act()
        return True
    except Exception as exc:        # noqa: B902 - reported below; the stop goes on
        gone = not node.context.ok()
        log = node.get_logger().warning if gone else node.get_logger().error
        log(f'stopping: {what} failed{" (the context is shut down)" if gone else ""}: '
            f'{type(exc).__name__}: {exc}')
        return False

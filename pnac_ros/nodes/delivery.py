"""
A node's last messages delivered: wait, bounded, until every reader has acknowledged them.

Reliable writers only: ``wait_for_all_acked`` returns once each matched reader has the
samples in its history (a reader that lags behind still gets them from there). Used at a
node's stop: the controller's final safe command, the simulator's last states.
"""

import time

from rclpy.duration import Duration

__all__ = ['wait_delivered']


def wait_delivered(publishers, seconds, logger=None, clock=time.monotonic):
    """
    Wait until every reader has acknowledged what `publishers` sent: `seconds` in all.

    None entries are skipped. Returns the topics whose samples some reader had not
    acknowledged by then, [] when every one was; `logger` (if given) warns of those.
    """
    end = clock() + seconds
    late = []
    for pub in publishers:
        if pub is None:
            continue
        if not pub.wait_for_all_acked(Duration(seconds=max(end - clock(), 0.0))):
            late.append(pub.topic_name)
    if late and logger is not None:
        logger.warning(f'not acknowledged by every reader within {seconds:g} s: '
                       + ', '.join(late))
    return late

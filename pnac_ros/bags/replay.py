"""
`pnac replay BAG`: republish a bag's messages with their recorded timing and QoS.

Each topic gets a publisher of its recorded type with the QoS its publishers offered
(``offered_qos_profiles``; a latched topic replays latched, see
pnac_ros.bags.qos_yaml.replay_profile); messages go out serialized, exactly as recorded,
spaced by their recorded log times divided by --rate. A latched topic keeps only its
latest message (depth 1), so after each one the player waits (at most 1 s) until the
reliable readers have it. /clock is replayed from the bag
(also when --topics leaves it out; --no-clock turns it off), so nodes with use_sim_time
follow the recorded sim time. --delay waits for subscribers to match before the first
message; --loop repeats until Ctrl-C. At the end it waits (bounded) until every reliable
subscriber acknowledged the messages.
"""

import time

__all__ = ['Player', 'add_arguments', 'run_command']


class Player:
    """Publishers for the selected topics of a read bag, and the timed publishing loop."""

    def __init__(self, node, contents, topics, clock=True):
        from pnac_ros.bags import qos_yaml
        from pnac_ros.bags.schema import message_class
        from rclpy.duration import Duration
        from rclpy.qos import DurabilityPolicy
        self.node, self.publishers, self.latched = node, {}, set()
        wanted = set(topics) if topics else set(contents.channels)
        if clock and '/clock' in contents.channels:
            wanted.add('/clock')
        for topic in sorted(wanted):
            channel = contents.channels[topic]
            profiles = qos_yaml.decode(channel.metadata.get('offered_qos_profiles', ''),
                                       f'{contents.path}: {topic}: offered_qos_profiles')
            profile = qos_yaml.replay_profile(profiles)
            self.publishers[topic] = node.create_publisher(
                message_class(contents.type_name(topic)), topic, profile)
            if profile.durability == DurabilityPolicy.TRANSIENT_LOCAL:
                self.latched.add(topic)
        self.messages = [m for m in contents.messages if m.topic in self.publishers]
        self.ack_timeout = Duration(seconds=1)

    def play(self, rate, ok=lambda: True):
        """Publish every selected message once, at its recorded time / rate; return count."""
        if not self.messages:
            return 0
        t_bag, t_wall, sent = self.messages[0].log_time, time.monotonic(), 0
        for m in self.messages:
            due = t_wall + (m.log_time - t_bag) / 1e9 / rate
            while ok():
                wait = due - time.monotonic()
                if wait <= 0:
                    break
                time.sleep(min(wait, 0.1))
            if not ok():
                break
            self.publishers[m.topic].publish(m.data)
            if m.topic in self.latched:     # depth 1: let readers have it before the next
                self.publishers[m.topic].wait_for_all_acked(self.ack_timeout)
            sent += 1
        return sent

    def wait_for_acks(self, seconds):
        """Wait (at most `seconds` in all) for reliable subscribers to acknowledge."""
        from rclpy.duration import Duration
        end = time.monotonic() + seconds
        for pub in self.publishers.values():
            left = max(end - time.monotonic(), 0.0)
            pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9)))


def add_arguments(parser):
    """Options of `pnac replay`."""
    from pnac_ros.config.command_line import positive_float
    parser.add_argument('bag', metavar='BAG', help='an MCAP bag')
    parser.add_argument('--rate', type=positive_float, default=1.0, metavar='R',
                        help='playback speed factor (default 1: recorded timing)')
    parser.add_argument('--topics', nargs='+', default=None, metavar='TOPIC',
                        help='replay only these topics (and /clock)')
    parser.add_argument('--loop', action='store_true', help='replay until interrupted')
    parser.add_argument('--no-clock', action='store_true',
                        help="do not publish the bag's /clock")
    parser.add_argument('--delay', type=float, default=0.5, metavar='SEC',
                        help='seconds to wait for subscribers before the first message')
    parser.add_argument('--partial', action='store_true',
                        help='replay the readable part of a truncated bag')


def _contents(args):
    from pnac_ros.bags.reader import read_bag
    from pnac_ros.config.command_line import CommandError
    topics = None if not args.topics else set(args.topics) | {'/clock'}
    contents = read_bag(args.bag, topics=topics, partial=args.partial)
    unknown = [t for t in args.topics or () if t not in contents.channels]
    if unknown:
        raise CommandError(f'{args.bag}: no topic {unknown[0]} in the bag (it has '
                           f'{", ".join(sorted(contents.channels))})')
    return contents


def run_command(args):
    """Replay the bag; print what was sent."""
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.node import Node
    from pnac_ros.bags.reader import BagError
    from pnac_ros.config.command_line import CommandError
    from pnac_ros.wire.rclpy_tools import shutdown
    try:
        contents = _contents(args)
    except (BagError, ValueError) as exc:
        raise CommandError(str(exc)) from None
    rclpy.init(args=[])
    node = Node('replay')
    try:
        try:
            player = Player(node, contents, args.topics, clock=not args.no_clock)
        except ValueError as exc:
            raise CommandError(str(exc)) from None
        time.sleep(max(args.delay, 0.0))
        start, sent, rounds = time.monotonic(), 0, 0
        while True:
            sent += player.play(args.rate, rclpy.ok)
            rounds += 1
            if not (args.loop and rclpy.ok()):
                break
        if not rclpy.ok():
            raise KeyboardInterrupt
        player.wait_for_acks(5.0)
        print(f'replayed {sent} messages on {len(player.publishers)} topics '
              f'({", ".join(sorted(player.publishers))}) in {time.monotonic() - start:.2f} s, '
              f'rate {args.rate:g}, {rounds} round(s)')
        return 0
    except (KeyboardInterrupt, ExternalShutdownException):
        print('replay: interrupted')
        return 130
    except Exception:               # noqa: B902 - a call cut short by Ctrl-C's shutdown
        if rclpy.ok():
            raise
        print('replay: interrupted')
        return 130
    finally:
        node.destroy_node()
        shutdown()

"""
`pnac monitor`: watch the running graph live (``ros2 topic hz`` and ``echo`` in one view).

Refreshes the terminal every --period seconds until Ctrl-C: every topic with its type,
publishers and rate, the latest published and applied gains with their tags and safety
margins, the episode and its return, and every /diagnostics status. ``--once`` waits (at
most --timeout seconds) until /pnac/step is discovered, listens for --window seconds
and prints one snapshot (``--json`` as JSON, for scripts); exit 0, or 1 with --once when
no pnac topic was found.
"""

import json
import sys

__all__ = ['add_arguments', 'render', 'run_command']


def add_arguments(parser):
    """Options of `pnac monitor`."""
    from pnac_ros.config.command_line import positive_float
    parser.add_argument('--once', action='store_true', help='print one snapshot and exit')
    parser.add_argument('--json', action='store_true', help='print snapshots as JSON')
    parser.add_argument('--window', type=positive_float, default=2.0, metavar='SEC',
                        help='seconds of messages a rate is measured over (and, with '
                             '--once, listened to before the snapshot; default 2)')
    parser.add_argument('--period', type=positive_float, default=1.0, metavar='SEC',
                        help='seconds between refreshes (default 1)')
    parser.add_argument('--timeout', type=positive_float, default=10.0, metavar='SEC',
                        help='--once: seconds to wait for a pnac topic (default 10)')
    parser.add_argument('--config', default=None, metavar='FILE',
                        help='safe-region YAML for the margins (default: /pnac/safe_region)')


def _fmt(value, spec='.4g'):
    return '-' if value is None else format(value, spec)


def render(snap):
    """Return the snapshot as a text table."""
    lines = [f'pnac monitor: {len(snap["nodes"])} nodes ({", ".join(snap["nodes"])}), '
             f'rates over {snap["window_seconds"]:g} s', '',
             f'{"topic":<24} {"type":<38} {"pubs":>4} {"rate Hz":>9} {"messages":>9}']
    for t in snap['topics']:
        lines.append(f'{t["name"]:<24} {t["type"]:<38} {t["publishers"]:>4} '
                     f'{_fmt(t["rate_hz"], ".1f"):>9} {t["messages"]:>9}')
    lines.append('')
    for key in ('published', 'applied'):
        g = snap['gains'][key]
        if g is None:
            lines.append(f'{key} gains: none yet')
            continue
        inside = {True: 'inside', False: 'OUTSIDE', None: '?'}[g.get('inside')]
        lines.append(f'{key} gains: {[round(v, 4) for v in g["values"]]} ({g["tag"]!r}), '
                     f'margin {_fmt(g.get("margin"))} {inside} (region from '
                     f'{snap["region_source"] or "nowhere yet"})')
    ep = snap['episode']
    so_far = f'{ep["return_so_far"]:.4f}' + ('' if ep['whole'] else ' (joined mid-episode)')
    lines.append(f'episode {_fmt(ep["episode"], "d")} step {_fmt(ep["step"], "d")}: return '
                 f'so far {so_far}; last whole episode '
                 f'{_fmt(ep["last_episode"], "d")}: return {_fmt(ep["last_return"])}')
    lines.append('')
    for name, d in sorted(snap['diagnostics'].items()):
        lines.append(f'{d["level"]:<5} {name}: {d["message"]}')
    return '\n'.join(lines)


def _region(path):
    from pnac_ros.config.command_line import CommandError
    from pnac_ros.config.regions import ConfigError, load_safe_region
    if path is None:
        return None
    try:
        return load_safe_region(path)[0]
    except ConfigError as exc:
        raise CommandError(str(exc)) from None


def run_command(args):
    """
    Run the live view (or one snapshot with --once).

    Ctrl-C (SIGINT) and SIGTERM only end the loop between callbacks (StopSignals, as in the
    nodes' main): no KeyboardInterrupt can land inside a callback (in the middle of a
    message's deserialization it surfaced as a TypeError and the view exited 1). The
    signal handlers of the caller are restored afterwards.
    """
    from pnac_ros.wire.rclpy_tools import StopSignals
    region = _region(args.config)
    with StopSignals() as signals:
        return _view(args, region, lambda: signals.received is not None)


def _view(args, region, stopped):
    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions
    from pnac_ros.live.view import GraphView
    from pnac_ros.wire.rclpy_tools import drain, shutdown
    rclpy.init(args=[], signal_handler_options=SignalHandlerOptions.NO)
    view = GraphView(window=args.window, region=region)
    executor = SingleThreadedExecutor()
    executor.add_node(view)
    try:
        if args.once:
            drain(executor, args.timeout, lambda: stopped() or view.watching('/pnac/step'))
            if stopped():
                return 0
            if not view.watching('/pnac/'):
                print(f'pnac monitor: no pnac topic found within {args.timeout:g} s (is a '
                      'graph running on this ROS_DOMAIN_ID?)', file=sys.stderr)
                return 1
            drain(executor, args.window, stopped)
            snap = view.snapshot()
            print(json.dumps(snap) if args.json else render(snap))
            return 0
        while rclpy.ok() and not stopped():
            drain(executor, args.period, stopped)
            snap = view.snapshot()
            if args.json:
                print(json.dumps(snap), flush=True)
            else:
                sys.stdout.write('\x1b[H\x1b[2J' + render(snap) + '\n')
                sys.stdout.flush()
        return 0
    except ExternalShutdownException:
        return 0
    except Exception:       # noqa: B902 - an rclpy call cut short by a shutdown from outside
        if rclpy.ok():
            raise
        return 0
    finally:
        executor.shutdown()
        view.destroy_node()
        shutdown()

"""
`pnac foxglove`: serve a running graph to Foxglove (a WebSocket, foxglove-sdk).

Attaches to the graph on this ROS domain and serves the gains, applied gains, per-episode
returns, safety margins, diagnostics and the safe region (pnac_ros.live.foxglove_bridge)
until Ctrl-C. Open Foxglove, connect to ``ws://HOST:PORT`` (Foxglove WebSocket) and import
the shipped layout ``docs/foxglove/pnac_layout.json`` once. The region's gain names and row
labels come from the run's parameters (--params, --task or --task-file); without them,
from /pnac/safe_region (gains g0, g1, ...).
"""

__all__ = ['add_arguments', 'run_command']


def add_arguments(parser):
    """Options of `pnac foxglove`."""
    from pnac_ros.config.command_line import positive_int
    parser.add_argument('--port', type=positive_int, default=8765, help='WebSocket port (8765)')
    parser.add_argument('--host', default='127.0.0.1',
                        help='address to listen on (default 127.0.0.1; 0.0.0.0 for all)')
    parser.add_argument('--params', default=None, metavar='FILE',
                        help="the run's parameter file (for the gain names and row labels)")
    parser.add_argument('--task', default=None, help='or a task by name (its config/TASK.yaml)')
    parser.add_argument('--task-file', default=None, metavar='FILE', help='or a task file')


def _region(args):
    from pnac_ros.config.params import load_parameters
    from pnac_ros.config.run_config import load_region
    from pnac_ros.config.tasks import default_params
    if not (args.params or args.task or args.task_file):
        return None
    name = args.params or default_params(args.task, args.task_file)
    p = load_parameters(name, overrides={'task': args.task or ('file' if args.task_file
                                                               else None),
                                         'task_file': args.task_file})
    return load_region(p)[1]


def run_command(args):
    """Serve until Ctrl-C (exit 0)."""
    import rclpy
    from pnac_ros.config.command_line import CommandError
    from pnac_ros.live.foxglove_bridge import FoxgloveBridge
    from pnac_ros.config.regions import ConfigError
    try:
        region = _region(args)
    except (ConfigError, ValueError) as exc:
        raise CommandError(str(exc)) from None
    rclpy.init()
    try:
        node = FoxgloveBridge(region, args.port, args.host)
    except RuntimeError as exc:         # the port is taken
        rclpy.try_shutdown()
        raise CommandError(f'cannot serve on {args.host}:{args.port}: {exc}') from None
    print(f'serving the graph to Foxglove on ws://{args.host}:{node.port} (Ctrl-C to stop)',
          flush=True)
    try:
        rclpy.spin(node)
    except KeyboardInterrupt:
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0

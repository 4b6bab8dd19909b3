"""
`pnac operator ACTION`: freeze, resume or roll back the running learner.

With --run (bringup's run folder: its run.json names the key file and the run's binding)
or --key with --binding (the learner logs its binding at start), authentication on, the
action goes out as a signed request on /pnac/operator_request
(pnac_ros.wire.operator_requests), once the learner's reader is matched; without it, as
a call of the learner's std_srvs/Trigger service. Either way the command waits (bounded by
--timeout) for the learner's answer and prints it: exit 0 when
the action was taken, 1 when the learner refused it, 2 when no answer came.
"""

__all__ = ['add_arguments', 'run_command']


def add_arguments(parser):
    """Options of `pnac operator`."""
    from pnac_ros.wire.operator_requests import ACTIONS
    parser.add_argument('action', choices=ACTIONS, help='what the learner is to do')
    parser.add_argument('--run', dest='run_dir', default=None, metavar='DIR',
                        help="bringup's run folder: the key file and binding of its run.json")
    parser.add_argument('--key', default=None, metavar='FILE',
                        help="the run's key file (gains.key in the run folder) when "
                             'authentication is on (with --run: instead of its key file)')
    parser.add_argument('--binding', default=None, metavar='TEXT',
                        help="the run's binding, as the learner logs it (with --key and no "
                             '--run)')
    parser.add_argument('--node', default='learner', help="the learner's node name")
    parser.add_argument('--timeout', type=float, default=15.0, metavar='SEC',
                        help='seconds to wait for the learner (default 15)')


def _run_settings(args):
    """Return (the key file or None, the binding) of --run, --key and --binding."""
    import json
    from pathlib import Path
    from pnac_ros.config.command_line import CommandError
    if args.run_dir is None:
        if args.key and args.binding is None:
            raise CommandError('--key needs the run: give --run DIR (the run folder of '
                               'bringup) or --binding TEXT (the learner logs it at start)')
        return args.key, args.binding or ''
    path = Path(args.run_dir) / 'run.json'
    try:
        run = json.loads(path.read_text(encoding='utf-8'))
        key_file, binding = run['gains_key'], run['binding']
    except (OSError, UnicodeDecodeError, ValueError, TypeError, KeyError) as exc:
        raise CommandError(f'--run: {path}: not a run file of bringup ({exc})') from None
    if not isinstance(key_file, str) or not isinstance(binding, str):
        raise CommandError(f'--run: {path}: gains_key and binding must be text')
    return args.key or key_file or None, binding


def _wait(executor, condition, deadline):
    import time
    while not condition():
        if time.monotonic() > deadline:
            return False
        executor.spin_once(timeout_sec=0.05)
    return True


def _signed(node, executor, args, key, deadline):
    """Send a signed request; return (answer text or None, why no answer)."""
    from pnac_ros.wire import messages, qos
    from pnac_ros.wire.operator_requests import request_label
    from std_msgs.msg import Float64MultiArray, String
    answers = []
    node.create_subscription(String, 'pnac/operator', lambda m: answers.append(m.data),
                             qos.EVENTS)
    pub = node.create_publisher(Float64MultiArray, 'pnac/operator_request', qos.REQUESTS)

    def matched():
        return any(i.node_name == args.node for i in
                   node.get_subscriptions_info_by_topic('/pnac/operator_request')) \
            and pub.get_subscription_count() > 0
    if not _wait(executor, matched, deadline):
        return None, f'no learner {args.node!r} reads /pnac/operator_request'
    label, seq = request_label(key, args.action)
    pub.publish(messages.array_message([], label))
    mine = f'(request seq={seq})'
    if not _wait(executor, lambda: any(mine in a for a in answers), deadline):
        return None, f'no answer to request seq={seq} on /pnac/operator'
    return next(a for a in answers if mine in a), ''


def _service(node, executor, args, deadline):
    """Call the learner's Trigger service; return (answer text or None, why no answer)."""
    from std_srvs.srv import Trigger
    client = node.create_client(Trigger, f'{args.node}/{args.action}')
    if not _wait(executor, client.service_is_ready, deadline):
        return None, f'no service {args.node}/{args.action}'
    future = client.call_async(Trigger.Request())
    if not _wait(executor, future.done, deadline):
        return None, f'no answer from {args.node}/{args.action}'
    r = future.result()
    return (r.message if r.success else f'refused: {r.message}'), ''


def run_command(args):
    """Send the action; print the learner's answer; exit 0 taken, 1 refused, 2 no answer."""
    import sys
    import time
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from pnac_ros.config.command_line import CommandError
    from pnac_ros.wire.gains_auth import GainsKey
    key_file, binding = _run_settings(args)
    try:
        key = GainsKey.from_file(key_file).bound(binding) if key_file else None
    except ValueError as exc:
        raise CommandError(f'--key: {exc}') from None
    context = Context()
    rclpy.init(args=[], context=context)
    try:
        node = rclpy.create_node('pnac_operator', context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        deadline = time.monotonic() + args.timeout
        answer, why = (_signed(node, executor, args, key, deadline) if key is not None
                       else _service(node, executor, args, deadline))
    finally:
        rclpy.try_shutdown(context=context)
    if answer is None:
        print(f'pnac operator: {why} within {args.timeout:g} s', file=sys.stderr)
        return 2
    print(answer)
    return 1 if answer.startswith('refused') else 0

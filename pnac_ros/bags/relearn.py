"""
`pnac relearn BAG`: re-run the learner offline on a bag's transitions; compare the gains.

The learner is rebuilt from the bag alone: the parameters in ``pnac_run`` (including the
controller's sigma), the region and initial gains in ``pnac_safe_region``, the task's
features. Every /pnac/step message is fed, in recorded order, through the learner node's
own code path (pnac_ros.wire.transitions.TransitionLearner) and each gains message the learner
would publish is compared with the recorded /pnac/gains sequence: same tag, every gain
within --tolerance (default 1e-9). Prints the count compared and the first divergence.
Exit status: 0 when the sequences agree, 1 when they diverge, 2 when the bag cannot be
used. A learner whose step sizes were changed at runtime diverges from that episode on
(the change is not in the bag).
"""

import json

__all__ = ['add_arguments', 'relearn_bag', 'run_command']


def _learner(contents):
    from pnac_ros.bags.metadata import (parameters_from_metadata, region_from_metadata, RUN,
                                        SAFE_REGION, task_from_metadata)
    from pnac_ros.core import NACAgent
    from pnac_ros.config.params import agent_config
    where = str(contents.path)
    for name in (RUN, SAFE_REGION):
        if name not in contents.metadata:
            raise ValueError(f'{where}: no {name} metadata record: relearn needs the '
                             "run's parameters and region from the recorder")
    p = parameters_from_metadata(contents.metadata[RUN], where)
    if p['algorithm'] == 'pnac-ps':
        raise ValueError(f'{where}: a pnac-ps run (parameter space: its gains follow the '
                         'episode returns, not the transitions); relearn replays pnac, '
                         'pnac-e and nac')
    region, theta0 = region_from_metadata(contents.metadata[SAFE_REGION], where)
    if theta0 is None:
        raise ValueError(f'{where}: metadata {SAFE_REGION} has no initial_gains')
    spec = task_from_metadata(contents.metadata[RUN], p, where)
    policy = spec.make_policy(p['sigma'])
    agent = NACAgent(policy, theta0, spec.n_baseline, agent_config(p), region.A, region.b)
    return p, region, spec, agent


def _computed(contents, p, region, spec, agent):
    """Yield (tag, gains) the learner publishes while it reads the recorded stream."""
    from pnac_ros.bags.reader import decode
    from pnac_ros.wire.messages import StepDecoder, tag
    from pnac_ros.wire.transitions import publishable, TransitionLearner
    stream, decoder = TransitionLearner(agent, spec), StepDecoder(spec.n_actions)
    yield tag('gains', episode=0), agent.theta.copy()
    for m in contents.messages:
        if m.topic != '/pnac/step':
            continue
        label = stream.feed(decoder.decode(decode(m)))
        if label is not None and publishable(region, p['algorithm'], agent.theta):
            yield label, agent.theta.copy()


def relearn_bag(path, tolerance=1e-9, partial=False, key=None):
    """
    Relearn from the bag at `path`; return the JSON-ready comparison.

    Only the learner's gains messages are compared (rising sequence numbers; with `key` a
    valid code too).
    """
    import numpy as np
    from pnac_ros.bags.metadata import bound_key
    from pnac_ros.bags.reader import decode, read_bag
    from pnac_ros.wire.gains_auth import learners_messages, unsigned
    from pnac_ros.wire.messages import label_of
    contents = read_bag(path, topics=('/pnac/step', '/pnac/gains'), partial=partial)
    p, region, spec, agent = _learner(contents)
    key = bound_key(key, contents)
    recorded = [d for _, _, d in learners_messages(
        [(label_of(d), list(d.data), d) for d in (
            decode(m) for m in contents.messages if m.topic == '/pnac/gains')], key)]
    if not recorded:
        raise ValueError(f'{path}: no /pnac/gains message to compare with')
    compared, first, computed_count = 0, None, 0
    for i, (label, theta) in enumerate(_computed(contents, p, region, spec, agent)):
        computed_count += 1
        if i >= len(recorded) or first is not None:
            continue
        msg = recorded[i]
        rec_label = unsigned(label_of(msg))
        values = np.array(msg.data, dtype=float)
        diff = float(np.max(np.abs(values - theta))) if values.shape == theta.shape \
            else float('inf')
        compared += 1
        if rec_label != label or not diff <= tolerance:
            first = {'index': i, 'computed_tag': label, 'recorded_tag': rec_label,
                     'computed': theta.tolist(), 'recorded': values.tolist(),
                     'max_abs_difference': diff}
    if first is None and computed_count != len(recorded):
        first = {'index': min(computed_count, len(recorded)), 'computed_count': computed_count,
                 'recorded_count': len(recorded),
                 'reason': 'the sequences differ in length'}
    return {'bag': str(path), 'task': p['task'], 'algorithm': p['algorithm'],
            'episodes': agent.episode, 'transitions': agent.steps, 'compared': compared,
            'recorded': len(recorded), 'computed': computed_count, 'tolerance': tolerance,
            'first_divergence': first, 'equal': first is None,
            'final_gains': agent.theta.tolist(), 'problem': contents.problem}


def add_arguments(parser):
    """Options of `pnac relearn`."""
    from pnac_ros.config.command_line import positive_float
    parser.add_argument('bag', metavar='BAG', help='an MCAP bag written by the recorder')
    parser.add_argument('--tolerance', type=positive_float, default=1e-9, metavar='TOL',
                        help='largest allowed absolute difference per gain (default 1e-9)')
    parser.add_argument('--json', action='store_true', help='print the result as JSON')
    parser.add_argument('--partial', action='store_true',
                        help='relearn from the readable part of a truncated bag')
    parser.add_argument('--key', default=None, metavar='FILE',
                        help="the run's gains key: compare only gains with a valid code")


def _report(r):
    head = (f'relearn {r["bag"]}: {r["task"]}, {r["algorithm"]}: {r["episodes"]} episodes, '
            f'{r["transitions"]} transitions; {r["computed"]} gains computed, '
            f'{r["recorded"]} recorded, {r["compared"]} compared (tolerance {r["tolerance"]:g})')
    f = r['first_divergence']
    if f is None:
        return head + '\nEQUAL: the recomputed gains match the recorded /pnac/gains'
    if 'reason' in f:
        return head + (f'\nDIVERGED at message {f["index"]}: {f["reason"]} (computed '
                       f'{f["computed_count"]}, recorded {f["recorded_count"]})')
    return head + (f'\nDIVERGED at message {f["index"]}: computed {f["computed_tag"]!r} '
                   f'{f["computed"]}, recorded {f["recorded_tag"]!r} {f["recorded"]} '
                   f'(max |difference| {f["max_abs_difference"]:.3g})')


def run_command(args):
    """Relearn; print the comparison; exit 0 equal, 1 diverged, 2 unusable bag."""
    import sys
    from pnac_ros.bags.reader import BagError
    from pnac_ros.config.command_line import quiet_stdout
    from pnac_ros.wire.gains_auth import GainsKey
    try:
        key = GainsKey.from_file(args.key) if args.key else None
        with quiet_stdout():
            result = relearn_bag(args.bag, args.tolerance, args.partial, key)
    except (BagError, ValueError, OSError, RuntimeError) as exc:
        print(f'pnac relearn: error: {exc}', file=sys.stderr)
        return 2
    print(json.dumps(result) if args.json else _report(result))
    return 0 if result['equal'] else 1

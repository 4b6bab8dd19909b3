"""
`pnac audit BAG`: prove from a bag that no unsafe gain was published or applied.

With --key (the run's key) it also checks that every applied gain is one the learner sent
(foreign /pnac/gains messages, and /pnac/applied_gains messages the controller did not
sign, are then counted, not checked against the region: the controller's signed answers
say what reached the plant); with --summary (the run's summary.json) that
the bag holds exactly the run's gains messages: a missing one is an incomplete record and
fails the audit (exit 1).

Every /pnac/gains and /pnac/applied_gains message is decoded with the bag's own schema
(mcap_ros2, independent of the nodes' code) and checked against the safe region: the
bag's ``pnac_safe_region`` metadata, or --config (a safe-region YAML, or a parameter file
naming one), which takes precedence. Prints the number checked, the worst margin and the
first violation (time, topic, tag, gains, the violated rows). Exit status: 0 when nothing
violates (and the record checks pass), 1 when something does, 2 when the bag or the region
cannot be used (missing, truncated or corrupt bag, no metadata and no --config, gains of
the wrong length, no gain message at all); --partial audits the readable part of a
truncated bag. The learner's deployments (/pnac/deployment and its certificates) are
audited too (pnac_ros.bags.deployment_check): inside the region, signed with --key, each
certificate's bounds recomputed from its returns, and with --summary every certificate
of the run in the bag.
"""

from datetime import datetime, timezone
import json

__all__ = ['GAIN_TOPICS', 'add_arguments', 'audit_bag', 'run_command']

GAIN_TOPICS = ('/pnac/gains', '/pnac/applied_gains')
ARRAY_TYPE = 'std_msgs/msg/Float64MultiArray'


def _stamp(ns):
    return datetime.fromtimestamp(ns / 1e9, tz=timezone.utc).isoformat(timespec='microseconds')


def _region_from_config(path):
    from pnac_ros.config.run_config import load_region
    from pnac_ros.config.params import load_parameters
    from pnac_ros.config.regions import load_yaml, parse_safe_region
    found, data = load_yaml(path)
    if isinstance(data, dict) and 'safe_region' in data:
        return parse_safe_region(data, found)[0], f'--config {found}'
    _, region, _ = load_region(load_parameters(found))
    return region, f'--config {found} (safe_region_file {region.source})'


def _region(contents, config):
    from pnac_ros.bags.metadata import region_from_metadata, SAFE_REGION
    if config is not None:
        return _region_from_config(config)
    if SAFE_REGION not in contents.metadata:
        raise ValueError(f'{contents.path}: no {SAFE_REGION} metadata record; give the '
                         'region with --config FILE')
    region, _ = region_from_metadata(contents.metadata[SAFE_REGION], str(contents.path))
    return region, f'bag metadata {SAFE_REGION}'


def _decoders(contents):
    from mcap_ros2.decoder import DecoderFactory
    factory, out = DecoderFactory(), {}
    for topic in GAIN_TOPICS:
        if topic not in contents.channels:
            continue
        channel = contents.channels[topic]
        schema = contents.schemas.get(channel.schema_id)
        if schema is None or schema.name != ARRAY_TYPE:
            raise ValueError(f'{contents.path}: {topic} is recorded as '
                             f'{schema.name if schema else "no schema"}, not {ARRAY_TYPE}')
        out[topic] = factory.decoder_for(channel.message_encoding, schema)
    return out


def _violation(region, theta, m):
    import numpy as np
    rows = list(region.violated_rows(theta)) if np.all(np.isfinite(theta)) else []
    return {'time': m['time'], 'log_time_ns': m['log_time'], 'topic': m['topic'],
            'gains': theta.tolist(), 'finite': bool(np.all(np.isfinite(theta))),
            'violated_rows': [{'row': int(i), 'label': region.row_labels[i],
                               'A_theta': float(region.A[i] @ theta),
                               'b': float(region.b[i])} for i in rows]}


def _read(paths, partial):
    """Return (contents of each bag, their gain messages decoded, in log-time order)."""
    from pnac_ros.bags.reader import read_bag
    bags, out = [], []
    for path in paths:
        contents = read_bag(path, topics=GAIN_TOPICS, partial=partial)
        decoders = _decoders(contents)
        for m in contents.messages:
            msg = decoders[m.topic](m.data)
            out.append({'topic': m.topic, 'log_time': m.log_time, 'time': _stamp(m.log_time),
                        'label': msg.layout.dim[0].label if msg.layout.dim else '',
                        'values': [float(v) for v in msg.data]})
        bags.append(contents)
    out.sort(key=lambda m: m['log_time'])
    return bags, out


def audit_bag(path, config=None, partial=False, key=None, summary=None):
    """
    Audit the bag at `path` (or the segments in a list of paths); return the result.

    The result is JSON-ready (ValueError if the bag is unusable). `key`: a GainsKey to
    check who sent the gains; `summary`: a summary.json to check that the bag holds every
    gains message of the run.
    """
    import numpy as np
    from pnac_ros.bags import record_check
    from pnac_ros.bags.deployment_check import check_deployments
    from pnac_ros.bags.metadata import bound_key
    from pnac_ros.wire.gains_auth import split_mac
    paths = [path] if isinstance(path, (str, bytes)) or not hasattr(path, '__iter__') \
        else list(path)
    bags, gains = _read(paths, partial)
    region, source = _region(bags[0], config)
    params = _parameter_section(paths, region, partial)
    key = bound_key(key, bags[0])       # the run's binding (config.run_binding)
    checked = dict.fromkeys(GAIN_TOPICS, 0)
    worst = first = None
    for m in gains:
        if key is not None and not record_check.signed(m, key):
            continue    # foreign: never applied (counted in the authentication section)
        theta = np.array(m['values'], dtype=float)
        label = split_mac(m['label'])[0]
        if theta.shape != (region.n,):
            raise ValueError(f'{path}: {m["topic"]} at {m["time"]} ({label!r}): '
                             f'{theta.size} gains, the region has {region.n} '
                             f'({", ".join(region.gain_names)})')
        checked[m['topic']] += 1
        margin = float(np.min(region.margins(theta))) if np.all(np.isfinite(theta)) \
            else float('-inf')
        if worst is None or margin < worst['margin']:
            worst = {'margin': margin, 'time': m['time'], 'topic': m['topic'],
                     'tag': label, 'gains': theta.tolist(),
                     'row': region.row_labels[int(np.argmin(region.margins(theta)))]
                     if np.isfinite(margin) else 'non-finite gains'}
        if first is None and not (np.all(np.isfinite(theta)) and region.contains(theta)):
            first = dict(_violation(region, theta, m), tag=label)
    if not sum(checked.values()) and params is None:
        raise ValueError(f'{", ".join(map(str, paths))}: no /pnac/gains or '
                         '/pnac/applied_gains message to audit')
    auth = record_check.authentication(gains, key) if key is not None else None
    record = record_check.completeness(gains, summary, key) if summary is not None else None
    deployment = check_deployments(paths, region, key, summary, partial)
    return {'bag': ', '.join(map(str, paths)), 'region_source': source,
            'gain_names': region.gain_names, 'rows': len(region.b),
            'checked': sum(checked.values()), 'checked_by_topic': checked,
            'worst_margin': worst, 'first_violation': first, 'safe': first is None,
            'complete': all(b.complete for b in bags),
            'problem': '; '.join(b.problem for b in bags if b.problem),
            'authentication': auth, 'record': record, 'deployment': deployment,
            'parameters': params,
            'passed': first is None and (auth is None or auth['ok'])
            and (record is None or record['complete']) and deployment['ok']
            and (params is None or params['ok'])}


def _parameter_section(paths, region, partial):
    """Return the audit of a tuned controller's /parameter_events (None: not a tuner's)."""
    from pnac_ros.bags.param_audit import audit_parameter_events, PARAM_TOPICS
    from pnac_ros.bags.reader import read_bag
    sections = [audit_parameter_events(read_bag(p, topics=PARAM_TOPICS, partial=partial),
                                       region) for p in paths]
    sections = [x for x in sections if x is not None]
    return sections[0] if len(sections) == 1 else (
        None if not sections else {'segments': sections, 'ok': all(x['ok'] for x in sections)})


def add_arguments(parser):
    """Options of `pnac audit`."""
    parser.add_argument('bag', metavar='BAG', nargs='+',
                        help='an MCAP bag written by the recorder (several: the segments '
                             'of one run, audited as one record)')
    parser.add_argument('--key', default=None, metavar='FILE',
                        help="the run's gains key file: check that every applied gain came "
                             'from the learner (authenticated, not replayed)')
    parser.add_argument('--summary', default=None, metavar='SUMMARY.json',
                        help="the run's summary.json: check that the bag holds exactly its "
                             'published and applied gains (a missing one fails the audit)')
    parser.add_argument('--config', default=None, metavar='FILE',
                        help='safe-region YAML or parameter file (wins over the metadata)')
    parser.add_argument('--json', action='store_true', help='print the result as JSON')
    parser.add_argument('--partial', action='store_true',
                        help='audit the readable part of a truncated bag')


def _report(r):
    lines = [f'audit {r["bag"]}: region from {r["region_source"]} ({r["rows"]} rows, gains '
             f'{", ".join(r["gain_names"])})',
             f'checked {r["checked"]} gain messages (' + ', '.join(
                 f'{t} {n}' for t, n in r['checked_by_topic'].items()) + ')']
    w = r['worst_margin']
    lines.append(f'worst margin {w["margin"]:.6g} ({w["row"]}) at {w["time"]} on '
                 f'{w["topic"]} {w["tag"]!r} {w["gains"]}')
    if r['problem']:
        lines.append(f'PARTIAL: {r["problem"]}')
    v = r['first_violation']
    if v is None:
        lines.append('SAFE: no published or applied gain outside the safe region')
    else:
        rows = '; '.join(f'row {x["row"]} {x["label"]!r}: {x["A_theta"]:.6g} > {x["b"]:.6g}'
                         for x in v['violated_rows']) or 'non-finite gains'
        lines.append(f'VIOLATION: first at {v["time"]} on {v["topic"]} {v["tag"]!r} gains '
                     f'{v["gains"]}: {rows}')
    from pnac_ros.bags.deployment_check import report_lines
    return '\n'.join(lines + _record_lines(r) + report_lines(r['deployment']))


def _record_lines(r):
    lines, a, c = [], r['authentication'], r['record']
    if a is not None:
        lines.append(f'authentication: {a["learner_gains"]} gains messages from the learner, '
                     f'{a["foreign_gains"]} foreign, {a["foreign_applied_gains"]} applied-gains '
                     'messages not signed by the controller (foreign), '
                     f'{a["applied_not_from_learner"]} applied gains not from the learner'
                     + (f', {a["applied_without_gains_in_bag"]} applied gains whose gains '
                        'message the bag lacks' if a['applied_without_gains_in_bag'] else ''))
        if not a['ok']:
            x = a['first_applied_not_from_learner']
            lines.append(f'UNAUTHENTICATED: applied at {x["time"]} {x["tag"]!r} {x["gains"]} '
                         "matches none of the learner's gains")
    if c is not None:
        lines.append(f'record: {c["held"]} of the {c["expected"]} gains messages of the '
                     f'summary in the bag, {len(c["extra"])} extra'
                     + (f', {len(c["last_words"])} sent by a learner as it was killed (not '
                        'counted)' if c.get('last_words') else ''))
        if not c['complete']:
            rows = [f'missing {x["topic"]} {x["tag"]!r} {x["gains"]}' for x in c['missing']]
            rows += [f'extra {x["topic"]} {x["tag"]!r} {x["gains"]}' for x in c['extra']]
            lines.append('INCOMPLETE RECORD: ' + '; '.join(rows[:10])
                         + (f' (and {len(rows) - 10} more)' if len(rows) > 10 else ''))
    return lines


def run_command(args):
    """Audit the bag; print the verdict; exit 0 safe, 1 violation, 2 unusable input."""
    import sys
    from pnac_ros.bags.reader import BagError
    from pnac_ros.bags.record_check import load_summary
    from pnac_ros.wire.gains_auth import GainsKey
    try:
        key = GainsKey.from_file(args.key) if args.key else None
        summary = load_summary(args.summary) if args.summary else None
        result = audit_bag(args.bag, args.config, args.partial, key, summary)
    except (BagError, ValueError, OSError) as exc:
        print(f'pnac audit: error: {exc}', file=sys.stderr)
        return 2
    print(json.dumps(result) if args.json else _report(result))
    return 0 if result['passed'] else 1

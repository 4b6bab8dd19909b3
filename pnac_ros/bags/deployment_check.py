"""
The deployment section of `pnac audit`: every deployment inside the region, signed, certified.

Reads /pnac/deployment (std_msgs/Float64MultiArray: the learner's deployed gains theta_D)
and /pnac/deployment_certificate (std_msgs/String, JSON; pnac_ros.wire.certificates) with
the bag's own schemas and checks:

- every deployment message has the region's length, finite values inside A theta <= b
  and the tag kind ``deployment``; with the run's key its code verifies (else it is
  counted foreign and not the learner's);
- every certificate (with a key: whose code verifies) is arithmetically right: the paired
  one-sided Student t bounds recomputed from its own returns (pnac_ros.core.deployment
  paired_bounds at its delta) equal its bounds, ``deployed`` is lower bound > margin,
  and its ``deployed_gains`` are the values of the learner's deployment message with its
  ``seq`` (a certificate whose message the bag lacks counts as unmatched);
- with the run's summary.json: every certificate it lists (``deployments``) is in the bag.
"""

import math

__all__ = ['DEPLOYMENT', 'CERTIFICATE', 'check_deployments']

DEPLOYMENT, CERTIFICATE = '/pnac/deployment', '/pnac/deployment_certificate'
TOPICS = (DEPLOYMENT, CERTIFICATE)
_TYPES = {DEPLOYMENT: 'std_msgs/msg/Float64MultiArray', CERTIFICATE: 'std_msgs/msg/String'}


def _messages(paths, partial):
    from mcap_ros2.decoder import DecoderFactory
    from pnac_ros.bags.reader import read_bag
    factory, out = DecoderFactory(), []
    for path in paths:
        contents = read_bag(path, topics=TOPICS, partial=partial)
        decoders = {}
        for topic in TOPICS:
            if topic in contents.channels:
                channel = contents.channels[topic]
                schema = contents.schemas.get(channel.schema_id)
                if schema is None or schema.name != _TYPES[topic]:
                    raise ValueError(f'{path}: {topic} is recorded as '
                                     f'{schema.name if schema else "no schema"}, not '
                                     f'{_TYPES[topic]}')
                decoders[topic] = factory.decoder_for(channel.message_encoding, schema)
        for m in contents.messages:
            msg = decoders[m.topic](m.data)
            if m.topic == DEPLOYMENT:
                out.append((m.topic, m.log_time, msg.layout.dim[0].label if msg.layout.dim
                            else '', [float(v) for v in msg.data]))
            else:
                out.append((m.topic, m.log_time, msg.data, None))
    return sorted(out, key=lambda m: m[1])


def _arithmetic(c):
    """Return '' when the certificate's bounds and verdict follow from its returns."""
    from pnac_ros.core.deployment import paired_bounds
    try:
        d = [a - b for a, b in zip(c['candidate_returns'], c['deployed_returns'], strict=True)]
        mean, _, lcb, ucb = paired_bounds(d, float(c['delta']))
    except (KeyError, TypeError, ValueError) as exc:
        return f'its returns cannot be tested: {exc}'
    for name, value in (('mean_difference', mean), ('lower_bound', lcb),
                        ('upper_bound', ucb)):
        got = float(c.get(name, math.nan))
        if not (got == value or math.isclose(got, value, rel_tol=1e-9, abs_tol=1e-12)):
            return f'{name} {got!r}, its returns give {value!r}'
    if bool(c.get('deployed')) != bool(lcb > float(c.get('margin', 0.0))):
        return f'deployed is {c.get("deployed")!r} with lower bound {lcb!r}'
    if int(c.get('episodes', -1)) != len(d):
        return f'episodes {c.get("episodes")!r} but {len(d)} pairs of returns'
    return ''


def check_deployments(paths, region, key=None, summary=None, partial=False):
    """Return the deployment section of the audit (JSON-ready; 'ok' is its verdict)."""
    import numpy as np
    from pnac_ros.wire.certificates import DEPLOYMENT_KIND, read_certificate
    from pnac_ros.wire.gains_auth import split_mac
    from pnac_ros.wire.tags import seq_of
    learner, foreign, outside, wrong = {}, 0, [], []
    certificates = []
    for topic, _, data, values in _messages(paths, partial):
        if topic == CERTIFICATE:
            certificates.append(data)
            continue
        if key is not None and not key.verify(data, values):
            foreign += 1
            continue
        theta = np.array(values, dtype=float)
        head = split_mac(data)[0]
        if head.split()[:1] != [DEPLOYMENT_KIND]:
            wrong.append({'tag': head, 'why': 'not a deployment tag'})
        elif theta.shape != (region.n,) or not (np.all(np.isfinite(theta))
                                                and region.contains(theta)):
            outside.append({'tag': head, 'gains': values})
        learner[seq_of(head)] = values
    checked, bad, unmatched = [], [], []
    for text in certificates:
        try:
            c, signed = read_certificate(text, key)
        except ValueError as exc:
            bad.append({'certificate': text[:200], 'why': str(exc)})
            continue
        if key is not None and not signed:
            foreign += 1
            continue
        why = _arithmetic(c)
        if why:
            bad.append({'test': c.get('test'), 'why': why})
        if learner.get(int(c.get('seq', 0))) != [float(v) for v in c['deployed_gains']]:
            unmatched.append({'test': c.get('test'), 'seq': c.get('seq')})
        checked.append(c)
    listed = (summary or {}).get('deployments', [])
    held = {(c.get('test'), c.get('seq')) for c in checked}
    missing = [{'test': c.get('test'), 'seq': c.get('seq')} for c in listed
               if (c.get('test'), c.get('seq')) not in held] if summary is not None else []
    last = max(learner.items())[1] if learner else None
    return {'messages': len(learner), 'foreign': foreign, 'outside_region': outside,
            'wrong_kind': wrong, 'certificates': len(checked),
            'deployed': sum(bool(c.get('deployed')) for c in checked),
            'bad_certificates': bad, 'unmatched_certificates': unmatched,
            'missing_certificates': missing, 'deployed_gains': last,
            'authenticated': key is not None,
            'ok': not (outside or wrong or bad or unmatched or missing)}


def report_lines(d):
    """Return the audit's text lines for the deployment section `d`."""
    if not d['messages'] and not d['certificates'] and not d['foreign']:
        return ['deployment: no /pnac/deployment message in the bag']
    lines = [f'deployment: {d["messages"]} deployment messages' + (
        ' (authenticated)' if d['authenticated'] else '') + f', {d["foreign"]} foreign, '
        f'{d["certificates"]} certificates ({d["deployed"]} deployed), deployed gains '
        f'{d["deployed_gains"]}']
    for name, what in (('outside_region', 'OUTSIDE THE REGION'), ('wrong_kind', 'WRONG KIND'),
                       ('bad_certificates', 'BAD CERTIFICATE'),
                       ('unmatched_certificates', 'CERTIFICATE WITHOUT ITS DEPLOYMENT'),
                       ('missing_certificates', 'CERTIFICATE MISSING FROM THE BAG')):
        for row in d[name][:5]:
            lines.append(f'{what}: {row}')
    return lines

"""
The MCAP metadata records of a pnac_ros bag: the safe region and the run's settings.

``pnac_safe_region``: ``A``, ``b``, ``gain_names`` (JSON: a list of rows, a list, a list of
names), with ``row_labels``, ``initial_gains`` and ``source`` (the region file).
``pnac_run``: task, algorithm, seed, trial, package_version, the parameter file and the
safe-region file (``parameters_file`` / ``parameters_yaml``, ``safe_region_file`` /
``safe_region_yaml``: paths and whole contents; for a joint task also ``task_file`` /
``task_file_yaml``) and ``parameters``: every validated parameter value the run's nodes
were given (JSON), which ``pnac relearn`` rebuilds the learner from (a joint task from the
recorded task file, so the bag needs no file of the run).
"""

import json

import numpy as np
from pnac_ros import __version__
from pnac_ros.config.params import PARAMETERS
from pnac_ros.core import SafeRegion, SafeRegionError

__all__ = ['RUN', 'SAFE_REGION', 'bound_key', 'parameters_from_metadata', 'region_from_metadata',
           'run_record', 'safe_region_record', 'task_from_metadata']

SAFE_REGION = 'pnac_safe_region'
RUN = 'pnac_run'


def safe_region_record(region, theta0=None):
    """Return the ``pnac_safe_region`` record of a SafeRegion (and its initial gains)."""
    record = {'A': json.dumps(region.A.tolist()), 'b': json.dumps(region.b.tolist()),
              'gain_names': json.dumps(list(region.gain_names)),
              'row_labels': json.dumps(list(region.row_labels)),
              'source': str(region.source)}
    if theta0 is not None:
        record['initial_gains'] = json.dumps(np.asarray(theta0, float).tolist())
    return record


def _text(path):
    try:
        with open(path) as f:
            return f.read()
    except OSError as exc:
        return f'# could not be read: {exc}'


def run_record(p, region, task_source=''):
    """Return the ``pnac_run`` record for validated parameters `p` and their region."""
    values = {k: v for k, v in p.items() if k in PARAMETERS}
    task = {'task_file': str(task_source), 'task_file_yaml': _text(task_source)} \
        if task_source else {}
    return {**task, 'task': p['task'], 'algorithm': p['algorithm'], 'seed': str(p['seed']),
            'trial': str(p['trial']), 'package_version': __version__,
            'parameters_file': p.get('_file', ''), 'parameters_yaml': _text(p['_file'])
            if p.get('_file') else '', 'safe_region_file': str(region.source),
            'safe_region_yaml': _text(region.source), 'parameters': json.dumps(values)}


def _json(record, key, where):
    if key not in record:
        raise ValueError(f'{where}: metadata {key!r} is missing')
    try:
        return json.loads(record[key])
    except (TypeError, json.JSONDecodeError) as exc:
        raise ValueError(f'{where}: metadata {key!r} is not JSON: {exc}') from None


def region_from_metadata(record, where):
    """Return (SafeRegion, initial gains or None) from a ``pnac_safe_region`` record."""
    A, b = _json(record, 'A', where), _json(record, 'b', where)
    names = _json(record, 'gain_names', where)
    labels = _json(record, 'row_labels', where) if 'row_labels' in record else None
    try:
        region = SafeRegion(np.array(A, dtype=float), np.array(b, dtype=float), names,
                            labels, source=f'{where} metadata {SAFE_REGION}')
    except (SafeRegionError, ValueError, TypeError) as exc:
        raise ValueError(f'{where}: metadata {SAFE_REGION}: {exc}') from None
    theta0 = None
    if 'initial_gains' in record:
        theta0 = np.array(_json(record, 'initial_gains', where), dtype=float)
    return region, theta0


def parameters_from_metadata(record, where):
    """Return the validated parameter dict stored in a ``pnac_run`` record."""
    values = _json(record, 'parameters', where)
    if not isinstance(values, dict):
        raise ValueError(f'{where}: metadata {RUN}.parameters: expected a mapping')
    out = {k: spec.default for k, spec in PARAMETERS.items()}
    for key, value in values.items():
        if key not in PARAMETERS:
            raise ValueError(f'{where}: metadata {RUN}.parameters: unknown parameter {key!r}')
        out[key] = PARAMETERS[key].check(key, value, f'{where}: metadata {RUN}.parameters')
    return out


def task_from_metadata(record, p, where):
    """Return the TaskSpec of a run: from its recorded task file, else by its parameters."""
    from pnac_ros.config.tasks import task_spec
    text = record.get('task_file_yaml')
    if not text:
        return task_spec(p)
    import yaml
    from pnac_ros.config.task_file import parse_task
    try:
        region = record.get('safe_region_yaml')     # exploration_sigma auto reads its model
        return parse_task(yaml.safe_load(text), f'{where} metadata {RUN}.task_file_yaml '
                                                f'({record.get("task_file", "")})',
                          yaml.safe_load(region) if region else None).spec()
    except yaml.YAMLError as exc:
        raise ValueError(f'{where}: metadata {RUN}.task_file_yaml is not YAML: {exc}') \
            from None


def bound_key(key, contents):
    """
    Return GainsKey `key` bound to the run of a bag's `contents` (its metadata), as its nodes.

    A key that is bound already, no key, and a bag recorded before run ids (its parameters
    have no ``run_id``: its codes are unbound) are returned as they are.
    """
    from pnac_ros.config.run_binding import binding_from_metadata
    if key is None or key.binding or SAFE_REGION not in contents.metadata:
        return key
    region, _ = region_from_metadata(contents.metadata[SAFE_REGION], str(contents.path))
    binding = binding_from_metadata(contents.metadata, region)
    return key if binding is None else key.bound(binding)

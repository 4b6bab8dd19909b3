"""summary.json and the experiment runner's figures for one `pnac bringup` run."""

import json

__all__ = ['ARTEFACTS', 'BAG', 'CHECKPOINT', 'KEY', 'RUN', 'STATE', 'add_deployment',
           'build_summary', 'deployment_summary', 'write_outputs', 'write_run_file']

ARTEFACTS = ('summary.json', 'returns.png', 'gain_trace.png', 'final_returns.png', 'run.mcap',
             'learner_checkpoint.npz', 'gains.key', 'run.json', 'controller_state.json')
BAG, CHECKPOINT, KEY = 'run.mcap', 'learner_checkpoint.npz', 'gains.key'
RUN, STATE = 'run.json', 'controller_state.json'


def build_summary(monitor, run, status, exit_codes, seconds):
    """Return the JSON-ready summary: `run` holds the run's settings (task, gate, ...)."""
    record = monitor.record(run['algorithm'], run['trial'], run['seed'])
    listed = monitor.all_messages()
    published, applied = listed['published_gains'], listed['applied_gains']
    foreign = listed['foreign_gains']
    summary = dict(run)
    summary.update(
        status=status, exit_codes=exit_codes, wall_seconds=seconds,
        episodes=len(record['returns']), returns=record['returns'], fell=record['fell'],
        falls=int(sum(record['fell'])), episode_steps=record['episode_steps'],
        steps=record['steps'], steps_per_second=record['steps_per_second'],
        gain_names=record['gain_names'],
        authentication='on' if run.get('gains_key') else 'off',
        published_gains=[m['values'] for m in published],
        applied_gains=[m['values'] for m in applied],
        published_gains_tags=[m['label'] for m in published],
        applied_gains_tags=[m['label'] for m in applied],
        foreign_gain_messages=monitor.foreign_count,
        foreign_loop_messages=dict(monitor.guard.foreign),
        foreign_messages_by_node=_foreign_by_node(monitor.statuses),
        foreign_gains=[{'tag': m['label'], 'values': m['values']} for m in foreign],
        published_gains_inside=[m['inside'] for m in published],
        applied_gains_inside=[m['inside'] for m in applied],
        all_published_inside_region=all(m['inside'] for m in published),
        all_applied_inside_region=all(m['inside'] for m in applied),
        final_gains=record['final_gains'], final_gains_safe=record['final_gains_safe'],
        final_margin=record['final_margin'],
        gate_reported_by_controller=monitor.controller_status.get('gate'),
        rejected_gain_messages=_int(monitor.controller_status.get('rejected gain messages')),
        record=record)
    return summary


def deployment_summary(checkpoint_path):
    """
    Return summary.json's deployment fields from the learner's checkpoint at the run's end.

    ``deployed_gains`` (theta_D; None without a checkpoint: no episode ended),
    ``deployment_tests`` and ``deployments`` (every test's certificate: pairs, mean
    difference, bounds, delta, method, the paired returns; pnac_ros.nodes.deployment).
    The checkpoint, written before each answer of the learner, survives its respawns.
    """
    from pathlib import Path
    from pnac_ros.config.checkpoint import deployment_state
    from pnac_ros.config.regions import ConfigError
    state = None
    if checkpoint_path and Path(checkpoint_path).is_file():
        try:
            state = deployment_state(checkpoint_path)
        except ConfigError:
            state = None
    if state is None:
        return {'deployed_gains': None, 'deployment_tests': 0, 'deployments': []}
    return {'deployed_gains': [float(v) for v in state['deployed']],
            'deployment_tests': int(state['tests']),
            'deployments': json.loads(str(state.get('certificates', '[]')))}


def add_deployment(summary, checkpoint_path, region):
    """
    Add the deployment fields to summary.json and its record (as run_trial's record has).

    Every plant episode is in ``returns``, test episodes included; ``certification_falls``
    counts the falls of the test episodes.
    """
    import numpy as np
    summary.update(deployment_summary(checkpoint_path))
    deployed, fell = summary['deployed_gains'], summary['fell']
    tests = {e for c in summary['deployments']
             for e in range(c['at_episode'] - 2 * c['episodes'], c['at_episode'])}
    summary['record'].update(
        plant_episodes=summary['episodes'], deployed_gains=deployed,
        deployed_gains_safe=deployed is not None and bool(region.contains(np.array(deployed))),
        deployments=summary['deployments'],
        certification_falls=int(sum(bool(f) for e, f in enumerate(fell) if e in tests)))
    return summary


def _foreign_by_node(statuses):
    """Return {node: {counter: n}} of the 'foreign ...' counts in the nodes' diagnostics."""
    out = {}
    for name, values in statuses.items():
        counts = {k: _int(v) for k, v in values.items() if k.startswith('foreign')}
        if counts:
            out[name.rsplit('/', 1)[-1]] = counts
    return out


def _int(text):
    try:
        return int(text)
    except (TypeError, ValueError):
        return None


def _plottable(record):
    return (record['returns'] and record['final_gains'] is not None
            and all(g is not None for g in record['gains']))


def write_run_file(out, s):
    """
    Write run.json at the start: the run id, its binding and key file (for `pnac operator --run`).

    The binding is not secret (a run id and two digests); the key stays in its own file.
    """
    from pnac_ros.config.command_line import write_new_file
    text = json.dumps({k: s[k] for k in ('run_id', 'binding', 'gains_key')}, indent=2) + '\n'
    write_new_file(out / RUN, lambda f: f.write(text.encode()))


def write_outputs(out, summary, region):
    """Write summary.json and, when the record is complete, the figures; return the names."""
    from pnac_ros.config.command_line import write_new_file
    from pnac_ros.experiment import plots
    from pnac_ros.experiment.run import summarise
    record, written = summary['record'], []
    title = (f'{summary["task"]} via ROS ({summary["processes"]}, {summary["mode"]}): '
             f'{summary["algorithm"]}, {summary["episodes"]} episodes')
    if _plottable(record):
        records = [record]
        write_new_file(out / 'returns.png', lambda f: plots.plot_returns(records, f, title))
        write_new_file(out / 'final_returns.png',
                       lambda f: plots.plot_final_returns(summarise(records), f, title))
        written += ['returns.png', 'final_returns.png']
        if region.n == 2:
            write_new_file(out / 'gain_trace.png',
                           lambda f: plots.plot_gain_trace(records, region, f))
            written.append('gain_trace.png')
    text = json.dumps(summary, indent=2, default=float) + '\n'
    write_new_file(out / 'summary.json', lambda f: f.write(text.encode()))
    return ['summary.json'] + written

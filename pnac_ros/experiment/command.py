"""`pnac experiment TASK`: train in-process, write records, summary and paper-style plots."""

ARTEFACTS = ('results.json', 'summary.json', 'returns.png', 'gain_trace.png',
             'final_returns.png')


def _algorithms(text):
    import argparse

    from pnac_ros.config.params import ALGORITHMS
    names = [a.strip() for a in text.split(',') if a.strip()]
    bad = [a for a in names if a not in ALGORITHMS]
    if not names or bad or len(set(names)) != len(names):
        raise argparse.ArgumentTypeError(
            f'expected a comma-separated list of distinct names from {",".join(ALGORITHMS)}; '
            f'got {text!r}')
    return names


def _counts(text):
    import argparse
    try:
        counts = [int(k) for k in text.split(',') if k.strip()]
    except ValueError:
        counts = []
    if not counts or any(k < 1 for k in counts):
        raise argparse.ArgumentTypeError(f'expected episode counts >= 1 like 30,60; got {text!r}')
    return counts


def add_arguments(parser):
    """Options of `pnac experiment`."""
    from pnac_ros.config.command_line import add_out_dir_arguments, positive_int
    from pnac_ros.config.tasks import TASK_FILES, TASKS
    parser.add_argument('task', nargs='?', choices=sorted(TASKS) + sorted(TASK_FILES),
                        default=None, help='a task by name (or give --task-file)')
    parser.add_argument('--task-file', default=None, metavar='FILE',
                        help='a joint task file (your robot): replaces the task; parameters '
                             'default to config/joint.yaml')
    parser.add_argument('--algorithms', type=_algorithms, default=['pnac', 'nac'],
                        help='comma-separated: pnac, nac, pnac-e, pnac-ps (parameter-space '
                             'exploration; default pnac,nac)')
    parser.add_argument('--trials', type=positive_int, default=1, metavar='N')
    parser.add_argument('--episodes', type=positive_int, default=None, metavar='M',
                        help="episodes per trial (default: the parameter file's episodes)")
    parser.add_argument('--seed', type=int, default=None, metavar='S',
                        help="base seed (default: the parameter file's seed)")
    parser.add_argument('--workers', type=positive_int, default=1, metavar='K',
                        help='trials in parallel processes (default 1; with --executor '
                             "ray and no --address: the local Ray instance's CPUs)")
    parser.add_argument('--executor', choices=('local', 'ray'), default='local',
                        help='local: a process pool here (default); ray: Ray tasks')
    parser.add_argument('--address', default=None, metavar='ADDR',
                        help='with --executor ray: the Ray cluster to join (default: start '
                             'a local instance)')
    parser.add_argument('--params', default=None, metavar='FILE',
                        help='ROS parameter YAML (default config/TASK.yaml)')
    parser.add_argument('--evaluate', type=positive_int, default=None, metavar='N',
                        help='evaluate the initial, final (and reference) gains on N '
                             'held-out episodes, with and without the exploration noise')
    parser.add_argument('--evaluate-at', type=_counts, default=[], metavar='K[,K...]',
                        help='with --evaluate: also the gains after K episodes')
    parser.add_argument('--json', action='store_true',
                        help='print only the JSON summary to stdout')
    parser.add_argument('--no-progress', action='store_true', help='no progress bar')
    add_out_dir_arguments(parser, 'runs/experiment', ARTEFACTS)


def format_table(summary):
    """Format the per-algorithm summary as an aligned text table."""
    head = (f'{"algorithm":<9} {"trials":>6} {"plant ep":>9} {"falls":>6} {"fell in":>8} '
            f'{"unsafe ep":>9} {"last-quarter return":>22} {"final safe":>10} '
            f'{"deployed":>9} {"steps/s":>9}')
    lines = [head]
    for alg, s in summary.items():
        safe = f'{s["final_gains_safe"].count(True)}/{s["trials"]}'
        ret = f'{s["mean_return_last_quarter"]:.3f} +- {s["std_return_last_quarter"]:.3f}'
        plant = f'{min(s["plant_episodes"])}' + (
            '' if min(s['plant_episodes']) == max(s['plant_episodes'])
            else f'-{max(s["plant_episodes"])}')
        falls = s['falls'] + s['certification_falls']
        lines.append(f'{alg:<9} {s["trials"]:>6} {plant:>9} {falls:>6} '
                     f'{s["trials_with_falls"]:>8} {s["unsafe_episodes"]:>9} {ret:>22} '
                     f'{safe:>10} {s["trials_deployed"]:>4}/{s["trials"]:<4} '
                     f'{s["steps_per_second"]:>9.0f}')
    lines.append('plant ep: every episode run, deployment tests included; falls: in training '
                 'and tests; deployed: trials whose gains passed a deployment test')
    return '\n'.join(lines)


def format_evaluation(evaluation, base):
    """Format the evaluation summary: median returns and fractions per algorithm."""
    refs = [base[mode]['reference'] for mode in ('noise', 'noise_free')]
    lines = [f'evaluation on {base["episodes"]} held-out episodes (median over trials); '
             f'initial {base["noise"]["initial"]:.4f} with noise, '
             f'{base["noise_free"]["initial"]:.4f} noise-free' +
             ('' if refs == [None, None] else '; reference ' + ' / '.join(
                 '-' if r is None else f'{r:.4f}' for r in refs))]
    for alg, modes in evaluation.items():
        for mode, keys in modes.items():
            for key, s in keys.items():
                frac = '' if s['median_fraction'] is None else \
                    f', fraction of the available improvement {s["median_fraction"]:.3f}'
                what = {'final': 'last iterate', 'deployed': 'deployed'}.get(
                    key, f'after {key} training episodes')
                lines.append(f'  {alg:<7} {mode:<10} {what:>12}: return '
                             f'{s["median_return"]:.4f}, relative improvement '
                             f'{s["median_relative"]:+.3f}{frac}')
    return '\n'.join(lines)


def run_command(args):
    """Run the experiment and write results.json, summary.json and the figures."""
    import json

    from pnac_ros.config.command_line import (CommandError, open_out_dir, quiet_stdout,
                                              write_json_and_report, write_new_file)
    from pnac_ros.experiment import plots
    from pnac_ros.experiment.assessment import (baseline, paired_differences,
                                                summarise_evaluation)
    from pnac_ros.experiment.run import run_experiment, summarise
    from pnac_ros.config.params import load_parameters
    from pnac_ros.config.regions import ConfigError, load_reference, load_safe_region
    from pnac_ros.config.tasks import default_params, task_spec
    from pnac_ros.experiment.evaluate import check_in_process
    if (args.task is None) == (args.task_file is None):
        raise CommandError('give a task or --task-file (one of them)')
    try:
        task = args.task or 'file'
        params = load_parameters(args.params or default_params(args.task, args.task_file),
                                 overrides={'seed': args.seed, 'task': task,
                                            'task_file': args.task_file})
        args.task = task_spec(params).name if args.task_file else task
        check_in_process(task_spec(params))
        episodes = args.episodes or params['episodes']
        region_file = params['safe_region_file'] or task_spec(params).safe_region_file
        region, theta0 = load_safe_region(region_file)     # fail early if bad
        reference, _ = load_reference(region_file)
        reference_noise_free, _ = load_reference(region_file, noise_free=True)
    except (ConfigError, ValueError) as exc:
        raise CommandError(str(exc)) from None
    evaluate = {'episodes': args.evaluate, 'at': args.evaluate_at} if args.evaluate else None
    if args.address and args.executor != 'ray':
        raise CommandError('--address is for --executor ray')
    with quiet_stdout():
        try:
            records = run_experiment(params, args.algorithms, args.trials, episodes,
                                     args.workers, progress=not args.no_progress,
                                     evaluate=evaluate, executor=args.executor,
                                     address=args.address)
        except RuntimeError as exc:         # no ray package, or Ray could not start
            raise CommandError(str(exc)) from None
        summary = summarise(records)
        base = baseline(params, theta0, reference, args.evaluate,
                        reference_noise_free) if evaluate else None
        out = open_out_dir(args)
        dump = json.dumps({'task': args.task, 'parameters': params, 'records': records})
        write_new_file(out / 'results.json', lambda f: f.write(dump.encode()))
        title = f'{args.task}: {args.trials} trials x {episodes} episodes'
        write_new_file(out / 'returns.png', lambda f: plots.plot_returns(records, f, title))
        write_new_file(out / 'final_returns.png',
                       lambda f: plots.plot_final_returns(summary, f, title))
        if region.n == 2:
            write_new_file(out / 'gain_trace.png', lambda f: plots.plot_gain_trace(
                records, region, f, reference=reference))
    result = {'task': args.task, 'trials': args.trials, 'episodes': episodes,
              'seed': params['seed'], 'critic': params['critic'], 'out': str(out),
              'algorithms': summary}
    text = format_table(summary)
    if evaluate:
        result['baseline'] = base
        result['evaluation'] = summarise_evaluation(records, base)
        text += '\n' + format_evaluation(result['evaluation'], base)
        pair = paired_differences(result['evaluation'], 'pnac', 'pnac-e')
        if pair is not None:
            result['pnac_minus_pnac_e'] = pair
            for mode, d in pair.items():
                text += (f'\n  pnac - pnac-e, final, {mode}: {d["mean"]:+.4f} (95 % CI '
                         f'{d["ci95"][0]:+.4f} .. {d["ci95"][1]:+.4f}; pnac better in '
                         f'{d["first_better"]} of {d["trials"]} trials)')
    write_json_and_report(out / 'summary.json', result, args.json, text,
                          f'wrote {out}/summary.json, results.json and figures')
    return 0

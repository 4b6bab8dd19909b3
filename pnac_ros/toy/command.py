"""The `pnac toy` subcommand: the Figure 1 problem (pnac_ros.toy.figure1), table and plot."""

from pnac_ros.toy.figure1 import ALGORITHMS, ITERATIONS, run_all, START, STEP, summary

__all__ = ['ARTEFACTS', 'add_arguments', 'format_table', 'run_command']

# See pnac_ros.cli for the command contract.
ARTEFACTS = ('toy.png', 'toy.json')


def add_arguments(parser):
    """Options of `pnac toy`."""
    from pnac_ros.config.command_line import add_out_dir_arguments, positive_float, positive_int
    add_out_dir_arguments(parser, 'runs/toy', ARTEFACTS)
    parser.add_argument('--iterations', type=positive_int, default=ITERATIONS, metavar='N',
                        help=f'iterations of each algorithm (default {ITERATIONS})')
    parser.add_argument('--step', type=positive_float, default=STEP, metavar='ALPHA',
                        help=f'fixed step size alpha (default {STEP})')
    parser.add_argument('--start', type=float, nargs=2, default=START, metavar=('X1', 'X2'),
                        help='feasible start point (default %(default)s)')
    parser.add_argument('--json', action='store_true',
                        help='print only a JSON object of the results to stdout')


def format_table(result):
    """Format the results as an aligned text table."""
    lines = [f'{"algorithm":<12} {"x1":>12} {"x2":>12} {"f(x)":>14} {"|x - x*|":>10}']
    for name in (*ALGORITHMS, 'x_star'):
        x = result[name]
        dist = result['distance'].get(name, 0.0)
        label = 'x* (KKT)' if name == 'x_star' else name
        lines.append(f'{label:<12} {x[0]:>12.8f} {x[1]:>12.8f} {result["f"][name]:>14.10f} '
                     f'{dist:>10.2e}')
    return '\n'.join(lines)


def run_command(args):
    """`pnac toy`: run the three algorithms, write toy.png and toy.json, report."""
    from pnac_ros.config.command_line import (CommandError, open_out_dir, quiet_stdout,
                                              write_json_and_report, write_new_file)
    from pnac_ros.toy.plot import plot_runs
    with quiet_stdout():            # solver chatter must not reach stdout (--json)
        try:
            runs = run_all(tuple(args.start), args.step, args.iterations)
        except ValueError as exc:
            raise CommandError(str(exc)) from None
        out = open_out_dir(args)    # only once there is something to write
        result = summary(runs, args.start, args.step, args.iterations)
        result['out'] = str(out)
        png = write_new_file(out / 'toy.png', lambda f: plot_runs(runs, f, args.step))
    result['figure'] = str(png)
    result['json'] = str(out / 'toy.json')
    write_json_and_report(out / 'toy.json', result, args.json, format_table(result),
                          f'wrote {result["figure"]} and {result["json"]}')
    return 0

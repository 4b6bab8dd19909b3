"""The text of ``pnac joint-region``: the region YAML with every figure of its check."""

from pnac_ros.config.joint_model import model_yaml

__all__ = ['yaml_text']


def _head(d, command):
    b = d['bounds']
    inertia = ("the URDF's inertia tags" if d['inertia_from_file'] else
               "pybullet's inertias from the collision shapes (inertia_from_file: false)")
    replaced = ', '.join(d['inertia']) or 'none'
    head = [f'Per-joint PD gains of {d["task_file"]}, kp N m/rad and kd N m s/rad.',
            f'Produced by `{command}`',
            '(pnac_ros/config/joint_region.py, pnac_ros/sims/urdf_region.py, '
            'pnac_ros/sims/coupled_check.py).',
            f"inertias: pybullet's, as the simulator loads them: {inertia}; links where "
            f"pybullet's differ from the URDF's tags: {replaced}",
            f'largest sampled pole radius over every box corner at M_min and M_max: '
            f'{d["radius"]:.4f} (< 1: each joint alone is stable)',
            f'step-velocity rows at v_d = {b["speed_fraction"]:g} x the URDF velocity limit '
            '(the peak velocity of each joint alone after the largest set-point step)',
            f'coupled arm, {d["seeds"]} seeded episodes with exploration noise per point, '
            f'{d["points"]} points ({d["corners"]} polygon corners, '
            f'{d["points"] - d["corners"]} interior) and the initial gains: 0 failures of the '
            f'checks: velocity <= {b["velocity_fraction"]:g} x the URDF limit, at the effort '
            f'limit in <= {b["saturation_share"]:.0%} of the steps, no growing error or energy, '
            f'no position-limit end; the initial gains within {b["margin"]:g} x those bounds']
    head += [f'shrunk: {h}' for h in d['history']] or ['shrunk: nothing (every point passed)']
    head += [f'initial gains: mean return {d["initial"]["return"]:.4f}; best sampled point '
             f'{d["best_point_return"]:.4f}',
             f'exploration sigma ({"auto" if d["sigma_auto"] else "the task file"}):']
    head += [f'  {r}' for r in d['sigma_reasons']]
    head += [f'  WARNING {w}' for w in d['sigma_warnings']]
    head += ['joint        M_min    M_max   e_max  v_d   effort | v peak / URDF limit, effort '
             'saturation: initial, worst corner, worst interior point']
    for i, r in enumerate(d['rows']):
        cells = []
        for fig in (d['initial'], d['worst'].get('corner'), d['worst'].get('interior')):
            cells.append('-' if fig is None else
                         f'{fig["velocity"][i]:.3g}/{r["velocity_limit"]:.3g} '
                         f'{fig["saturation"][i]:.0%}')
        head.append(f'  {r["joint"]:12s} {r["m_min"]:.4f} {r["m_max"]:.4f} {r["e_max"]:.3f} '
                    f'{r["v_max"]:.3f} {r["effort"]:g} | {", ".join(cells)}')
    return head


def yaml_text(d, command):
    """Return the region as safe-region YAML (and its model section), figures in comments."""
    out = [f'# {x}' for x in _head(d, command)] + [
        'safe_region:', '  description: >-',
        "    Per-joint boxes from each joint's sampled linearised loop, one peak-effort and one "
        'step-velocity row per joint, checked on the coupled arm.',
        f'  gains: [{", ".join(n for n in d["initial_gains"])}]', '  constraints:']
    for c in d['constraints']:
        if 'bounds' in c:
            out.append(f"    - {{bounds: {c['bounds']}, lower: {c['lower']:g}, upper: "
                       f"{c['upper']:g}, label: '{c['label']}'}}")
        else:
            terms = ', '.join(f'{g}: {v:g}' for g, v in c['row'].items())
            out.append(f"    - {{row: {{{terms}}}, upper: {c['upper']:g}, label: "
                       f"'{c['label']}'}}")
    out.append('  initial_gains: {' + ', '.join(f'{g}: {v:g}' for g, v in
                                                d['initial_gains'].items()) + '}')
    return '\n'.join(out + model_yaml(d['rows'])) + '\n'

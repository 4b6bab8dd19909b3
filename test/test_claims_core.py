"""
README claims that had no test, without a ROS graph.

A checkpoint of another run is refused naming the field; `pnac audit --config` with a
parameter file uses the region that file names; the G-norm projection at the condition
numbers the Fisher floor lets through (up to 1e10), judged against an exact rational
active-set enumeration (fractions.Fraction) that shares no code with the projection.
"""

from fractions import Fraction
import itertools
import json

import numpy as np
from pnac_ros.bags import metadata, qos_yaml
from pnac_ros.bags.writer import BagWriter
from pnac_ros.cli import main
from pnac_ros.config import checkpoint
from pnac_ros.config.params import agent_config, load_parameters
from pnac_ros.config.regions import config_path, ConfigError, load_safe_region
from pnac_ros.config.run_config import load_region
from pnac_ros.config.tasks import get_task
from pnac_ros.core import NACAgent, project, ProjectionError
from pnac_ros.core.fisher import spd_floor
from pnac_ros.wire import messages, qos
import pytest
from rclpy.serialization import serialize_message
import yaml

# -- checkpoints -------------------------------------------------------------------------


def _agent(params='ubot.yaml', **overrides):
    """Return (parameters, region, a fresh agent) of a run with these settings."""
    p = load_parameters(params, overrides=overrides)
    spec, region, theta0 = load_region(p)
    policy = spec.make_policy(p['sigma'])
    return p, region, NACAgent(policy, theta0, spec.n_baseline, agent_config(p),
                               region.A, region.b)


def _train(agent, p, episodes, seed):
    """Drive `agent` through short synthetic episodes (seeded) so that its state moves."""
    rng = np.random.default_rng(seed)
    spec = get_task(p['task'])
    n_phi, n_e = spec.n_baseline, spec.n_features
    for _ in range(episodes):
        agent.begin_episode()
        phi, e = rng.normal(size=n_phi), rng.normal(size=n_e)
        for _ in range(30):
            a = agent.policy.sample(agent.theta, e, rng)
            phi2, e2 = rng.normal(size=n_phi), rng.normal(size=n_e)
            a2 = agent.policy.sample(agent.theta, e2, rng)
            agent.observe(phi, e, a, -float(e @ e), phi2, e2, a2)
            phi, e = phi2, e2
        agent.observe(phi, e, a2, -1.0, done=True)
        agent.end_episode()


def _region_variant(tmp_path, old, new):
    """Write config/ubot_safe_region.yaml with `old` replaced by `new`; return its path."""
    text = config_path('ubot_safe_region.yaml').read_text()
    assert text.count(old) == 1, f'{old!r} is not a line of the shipped region file'
    path = tmp_path / 'variant_region.yaml'
    path.write_text(text.replace(old, new))
    return path


def _foreign_run(kind, tmp_path):
    """Return (p, region, agent) of a run that differs from the shipped uBot run in `kind`."""
    if kind == 'task':
        return _agent('arm.yaml')
    if kind == 'trial':
        return _agent(trial=3)
    if kind == 'A':         # another damping row: same shape, one coefficient differs
        path = _region_variant(tmp_path, 'row: {kp: 0.0175, kd: -1}', 'row: {kp: 0.018, kd: -1}')
    else:                   # kind == 'b': a lower top row, every coefficient the same
        path = _region_variant(tmp_path, 'row: {kd: 1}, upper: 11.3', 'row: {kd: 1}, upper: 11')
    return _agent(safe_region_file=str(path))


@pytest.mark.parametrize('kind, field', [('task', 'meta.task'), ('trial', 'meta.trial'),
                                         ('A', 'meta.A'), ('b', 'meta.b')])
def test_a_checkpoint_of_another_task_trial_or_region_is_refused(tmp_path, kind, field):
    p, region, agent = _foreign_run(kind, tmp_path)
    _train(agent, p, 2, seed=5)
    path = tmp_path / 'ckpt.npz'
    checkpoint.save(path, agent, p, region, next_episode=2)
    q, own_region, fresh = _agent()             # the shipped uBot run, trial 0
    if kind in ('A', 'b'):                      # the variant really differs only there
        other = 'b' if kind == 'A' else 'A'
        assert not np.array_equal(getattr(region, kind), getattr(own_region, kind))
        assert np.array_equal(getattr(region, other), getattr(own_region, other))
    before = fresh.state_dict()
    with pytest.raises(ConfigError) as refused:
        checkpoint.load(path, fresh, q, own_region)
    text = str(refused.value)
    assert text.startswith(f'{path}: {field} is ') and 'another run' in text, text
    after = fresh.state_dict()                  # nothing of the foreign state was taken
    assert after.keys() == before.keys()
    assert all(np.array_equal(np.asarray(after[k]), np.asarray(before[k])) for k in before)
    # the control: a checkpoint of this very run loads
    _train(fresh, q, 2, seed=5)
    checkpoint.save(tmp_path / 'own.npz', fresh, q, own_region, next_episode=2)
    _, _, again = _agent()
    assert checkpoint.load(tmp_path / 'own.npz', again, q, own_region) == 2
    assert again.theta.tolist() == fresh.theta.tolist()


# -- pnac audit --config with a parameter file ---------------------------------------------

ARRAY = 'std_msgs/msg/Float64MultiArray'
T0 = 1_800_000_000_000_000_000
# Inside the shipped uBot region; the fourth has kp 120 (the shipped box allows 20..160).
GAINS = [[35.0, 6.0], [50.0, 5.0], [90.0, 4.5], [120.0, 5.0]]


def _bag(path):
    """Write a bag like the recorder's: region metadata, gains, then the applied gains."""
    region, theta0 = load_safe_region('ubot_safe_region.yaml')
    bag = BagWriter(path)
    bag.add_metadata(metadata.SAFE_REGION, metadata.safe_region_record(region, theta0))
    latched = qos_yaml.encode([qos.LATCHED])
    t = T0
    for topic in ('/pnac/gains', '/pnac/applied_gains'):
        bag.channel(topic, ARRAY, latched)
        for k, values in enumerate(GAINS):
            t += 1_000_000
            bag.write(topic, serialize_message(messages.array_message(
                values, f'{topic.split("/")[-1]} episode={k}')), t)
    bag.close()
    return path


def _parameter_file(path, region_file=None, extra=None):
    """Write config/ubot.yaml, naming `region_file` and adding `extra` learner keys."""
    data = yaml.safe_load(config_path('ubot.yaml').read_text())
    if region_file is not None:
        data['/**']['ros__parameters']['safe_region_file'] = str(region_file)
    data['learner']['ros__parameters'].update(extra or {})
    path.write_text(yaml.safe_dump(data))
    return path


def _audit(capsys, *args):
    code = main(['audit', *[str(a) for a in args]])
    out = capsys.readouterr()
    return code, out.out, out.err


def test_audit_config_with_a_parameter_file_uses_the_region_it_names(tmp_path, capsys):
    bag = _bag(tmp_path / 'run.mcap')
    strict = tmp_path / 'strict_region.yaml'     # kp at most 100: the fourth gains leave it
    strict.write_text('safe_region:\n  gains: [kp, kd]\n  constraints:\n'
                      '    - {bounds: kp, lower: 20, upper: 100}\n'
                      '    - {bounds: kd, lower: 1, upper: 10}\n'
                      '  initial_gains: {kp: 35, kd: 6}\n')
    code, out, err = _audit(capsys, bag, '--json')      # the bag's own region: all inside
    assert code == 0, err
    assert json.loads(out)['region_source'] == 'bag metadata pnac_safe_region'
    params = _parameter_file(tmp_path / 'strict_params.yaml', strict)
    code, out, err = _audit(capsys, bag, '--config', params, '--json')
    assert code == 1, err
    result = json.loads(out)
    assert result['region_source'] == f'--config {params} (safe_region_file {strict})'
    assert result['rows'] == 4 and result['checked'] == 2 * len(GAINS)
    first = result['first_violation']         # the earliest message with kp > 100
    assert first['topic'] == '/pnac/gains' and first['gains'] == [120.0, 5.0]
    assert [(r['label'], r['A_theta'], r['b']) for r in first['violated_rows']] == [
        ('kp <= 100', 120.0, 100.0)]           # only the box's kp row: 120 > 100
    assert result['worst_margin']['margin'] == pytest.approx(-20.0)
    code, out, _ = _audit(capsys, bag, '--config', params)       # the readable report
    assert code == 1 and 'VIOLATION: first at' in out and '[120.0, 5.0]' in out
    # the shipped parameter file names the shipped region: the bag passes again
    shipped = config_path('ubot.yaml')
    code, out, err = _audit(capsys, bag, '--config', shipped, '--json')
    assert code == 0, err
    assert json.loads(out)['region_source'].startswith(f'--config {shipped} (safe_region_file ')


def test_audit_config_with_a_broken_parameter_file_is_unusable(tmp_path, capsys):
    bag = _bag(tmp_path / 'run.mcap')
    typo = _parameter_file(tmp_path / 'typo.yaml', extra={'actor_alfa': 0.1})
    code, out, err = _audit(capsys, bag, '--config', typo)
    assert code == 2 and out == ''
    assert 'typo.yaml' in err and 'actor_alfa: unknown parameter' in err, err
    mismatch = _parameter_file(tmp_path / 'arm_region.yaml', 'arm_safe_region.yaml')
    code, out, err = _audit(capsys, bag, '--config', mismatch)    # the arm's 24 gains
    assert code == 2 and out == '' and 'do not match task ubot' in err, err
    assert 'Traceback' not in err


# -- the projection at high condition numbers ----------------------------------------------


def _solve_exact(M, v):
    """Solve M z = v in rational arithmetic (Gauss-Jordan); None if M is singular."""
    n = len(v)
    rows = [list(r) + [v[i]] for i, r in enumerate(M)]
    for c in range(n):
        p = next((r for r in range(c, n) if rows[r][c] != 0), None)
        if p is None:
            return None
        rows[c], rows[p] = rows[p], rows[c]
        for r in range(n):
            if r != c and rows[r][c] != 0:
                f = rows[r][c] / rows[c][c]
                rows[r] = [a - f * b for a, b in zip(rows[r], rows[c])]
    return [rows[i][n] / rows[i][i] for i in range(n)]


def exact_projection(y, G, A, b):
    """
    Return argmin_{A x <= b} (y - x)^T G (y - x) exactly (Fractions of the float inputs).

    Tries every set of at most n rows as the active set and returns the point meeting the
    KKT conditions exactly (G (x - y) + A_S^T lam = 0, A_S x = b_S, lam >= 0, A x <= b):
    for a positive definite G that point is unique, the minimiser.
    """
    fr = np.vectorize(Fraction, otypes=[object])
    Gq, Aq, bq, yq = fr(G).tolist(), fr(A).tolist(), fr(b).tolist(), fr(y).tolist()
    n, m = len(yq), len(bq)
    Gy = [sum(g * v for g, v in zip(row, yq)) for row in Gq]
    for k in range(n + 1):
        for S in itertools.combinations(range(m), k):
            M = [Gq[i] + [Aq[r][i] for r in S] for i in range(n)] + \
                [Aq[r] + [Fraction(0)] * k for r in S]
            z = _solve_exact(M, Gy + [bq[r] for r in S])
            if z is None or any(lam < 0 for lam in z[n:]):
                continue
            x = z[:n]
            if all(sum(a * v for a, v in zip(Aq[r], x)) <= bq[r] for r in range(m)):
                return x
    raise AssertionError('no KKT point: the reference enumeration is broken')


def _objective(x, y, G):
    """(y - x)^T G (y - x) in exact arithmetic."""
    d = [Fraction(a) - Fraction(v) for a, v in zip(y, x)]
    return sum(d[i] * Fraction(G[i][j]) * d[j] for i in range(len(d)) for j in range(len(d)))


def _problem(seed, n, cond=None, m=None):
    """
    Make a polytope A x <= b around an interior point c, an SPD metric G and y = c + noise.

    With `cond`: G = Q diag(eig) Q^T, eigenvalues log-spaced from 1 to cond exactly.
    Without: a Fisher estimate of rank n - 1 (the mean of n - 1 outer products psi psi^T)
    floored by the critics' spd_floor, as a learner hands it to the projection.
    """
    rng = np.random.default_rng([seed, n, 0 if cond is None else int(np.log10(cond) * 10)])
    m = m or int(rng.integers(n + 1, 2 * n + 3))
    A = rng.normal(size=(m, n))
    c = rng.normal(size=n)
    b = A @ c + rng.uniform(0.05, 1.0, size=m)
    if cond is None:
        psi = rng.normal(size=(n - 1, n)) * 10.0 ** rng.uniform(-2, 2)
        G = spd_floor(psi.T @ psi / (n - 1))[0]
    else:
        Q, _ = np.linalg.qr(rng.normal(size=(n, n)))
        eig = np.exp(np.linspace(0.0, np.log(cond), n))
        rng.shuffle(eig)
        G = (Q * eig) @ Q.T
        G = 0.5 * (G + G.T)
    return A, b, G, c + 3.0 * rng.normal(size=n)


CONDS = (1e8, 1e9, 5e9, 1e10)       # 5e9: what spd_floor leaves (lambda_min = 2 lmax / 1e10)


def test_projection_is_exactly_feasible_at_fisher_floor_condition_numbers():
    returned = raised = 0
    for cond, n, seed in itertools.product(CONDS, (2, 3, 6, 12, 24), range(6)):
        A, b, G, y = _problem(seed, n, cond, m=int(2 * n + 2))
        assert np.linalg.cond(G) == pytest.approx(cond, rel=1e-3)
        try:
            x, cert = project(y, G, A, b, certificate=True)
        except ProjectionError:         # allowed: 'every time, or the call raises'
            raised += 1
            continue
        returned += 1
        assert np.all(A @ x <= b), (cond, n, seed, float(np.max(A @ x - b)))
        assert cert.min_margin >= 0.0
    assert returned >= 0.9 * (returned + raised), (returned, raised)


def test_projection_is_optimal_at_fisher_floor_condition_numbers():
    cases = [(cond, n, seed) for cond in CONDS for n in (2, 3) for seed in range(20)]
    cases += [(None, n, seed) for n in (2, 3) for seed in range(12)]      # floored estimates
    wrong = []
    for cond, n, seed in cases:
        A, b, G, y = _problem(seed, n, cond)
        best = exact_projection(y, G, A, b)
        f_best = _objective(best, y, G)
        try:
            x = project(y, G, A, b)
        except ProjectionError as exc:
            wrong.append((cond, n, seed, f'raised: {exc}'))
            continue
        assert np.all(A @ x <= b)
        if f_best == 0:                            # y inside: returned unchanged
            if not np.array_equal(x, y):
                wrong.append((cond, n, seed, 'y inside, not returned unchanged'))
            continue
        excess = float((_objective(x, y, G) - f_best) / f_best)
        if excess > 1e-6:       # (f(x) - f*) bounds |x - x*|_G^2: far from the optimum
            wrong.append((cond, n, seed, f'objective {1 + excess:.3g} x the optimum'))
    assert not wrong, f'{len(wrong)} of {len(cases)} projections not optimal: {wrong}'

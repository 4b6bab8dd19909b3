"""The agent's hyper-parameters (names as in the paper and the critics' sources)."""

from dataclasses import dataclass
import math

from pnac_ros.core.critics import CRITICS
from pnac_ros.core.qp_solvers import SOLVERS
from pnac_ros.core.schedules import ScheduleSpec

__all__ = ['AgentConfig', 'check_config']


@dataclass
class AgentConfig:
    """
    Hyper-parameters (schedules as numbers or dicts; see pnac_ros.config.params for meanings).

    ``critic`` picks the natural-gradient estimator (pnac_ros.core.critics); ``gamma`` is
    its discount (sarsa: gamma^t weighting when ``unbiased``; enac: of Psi and R; lstd: of
    the TD target; npg: only inside the reward-to-go). ``update_every`` is 'episode' or a
    step count (sarsa only); with 'episode' the actor steps after every
    ``update_episodes`` episodes; ``warmup_episodes`` episodes pass before the first
    step; ``window``, ``forgetting`` and ``ridge`` shape the least-squares critics
    (window 0: n + 1 episodes); ``settle_angle`` (degrees, 0 = off) lets the actor step
    only when successive w agree to within it; ``trust_region`` (0 = off) caps the
    G-length of a step; ``kl_episode`` (0 = off) bounds the KL between successive
    policies summed over an episode (G-length sqrt(2 kl_episode / T), T the steps per
    episode of the estimate's data); ``significance`` (0 = off) is the sign-flip test's
    p-value at and above which the step is 0, full at a quarter of it
    (pnac_ros.core.step_size); ``solver`` is the projection's QP solver (auto, daqp, osqp:
    pnac_ros.core.qp_solvers); ``fisher_discounted`` None means "same as ``unbiased``";
    ``history_len`` bounds the stored update and return history.

    Numerics (pnac_ros.core.numerics): a transition with |r| > ``reward_bound`` or an
    entry of phi, e or a above ``feature_bound`` in magnitude, or any non-finite one, is
    rejected at the door (0: auto, ``bound_multiple`` times the largest magnitude admitted
    so far, at least ``bound_multiple``; inf: finiteness only); an update leaving a state
    entry above ``state_bound`` (per step for the least-squares sums) or non-finite is
    undone; ``numerics_error_after`` rejections in a row make the level ERROR.
    """

    critic: str = 'npg'
    gamma: float = 0.99
    lam: float = 1.0
    critic_alpha: ScheduleSpec = 0.01
    actor_alpha: ScheduleSpec = 0.01
    variant: str = 'pnac'
    unbiased: bool = True
    normalise: str = 'none'
    update_every: str | int = 'episode'
    update_episodes: int = 1
    warmup_episodes: int = 0
    w_after_update: str = 'keep'
    w_decay: float = 0.5
    window: int = 0
    forgetting: float = 1.0
    ridge: float = 1e-6
    settle_angle: float = 0.0
    trust_region: float = 0.0
    kl_episode: float = 0.0
    significance: float = 0.0
    solver: str = 'auto'
    fisher_beta: float = 1.0
    fisher_mu: ScheduleSpec = 0.01
    fisher_discounted: bool | None = None
    fisher_closed_form: bool = False
    fisher_reset_on_update: bool = False
    history_len: int = 100000
    reward_bound: float = 0.0
    feature_bound: float = 0.0
    bound_multiple: float = 1e6
    state_bound: float = 1e12
    numerics_error_after: int = 5


def _integer(value: object, low: float) -> bool:
    return not isinstance(value, bool) and isinstance(value, int) and value >= low


def check_config(c: AgentConfig) -> None:
    """Raise ValueError naming the first field of ``c`` that is out of range."""
    if c.critic not in CRITICS:
        raise ValueError(f'critic must be one of {CRITICS}, got {c.critic!r}')
    if c.solver not in SOLVERS:
        raise ValueError(f'solver must be one of {SOLVERS}, got {c.solver!r}')
    ue = c.update_every
    if ue != 'episode' and not _integer(ue, 1):
        raise ValueError(f"update_every must be 'episode' or an int >= 1, got {ue!r}")
    low: float
    for name, low in (('update_episodes', 1), ('warmup_episodes', 0), ('window', 0),
                      ('history_len', 1), ('numerics_error_after', 1)):
        if not _integer(getattr(c, name), low):
            raise ValueError(f'{name} must be an integer >= {low}, got {getattr(c, name)!r}')
    for name, low, high in (('gamma', 0.0, 1.0), ('lam', 0.0, 1.0), ('forgetting', 0.0, 1.0),
                            ('ridge', 0.0, math.inf), ('settle_angle', 0.0, 180.0),
                            ('trust_region', 0.0, math.inf), ('kl_episode', 0.0, math.inf),
                            ('significance', 0.0, 1.0)):
        value = getattr(c, name)
        if isinstance(value, bool) or not isinstance(value, (int, float)) or \
                not low <= value <= high or not math.isfinite(value):
            raise ValueError(f'{name} must be a finite number in [{low}, {high}], '
                             f'got {value!r}')
    for name, low, closed in (('reward_bound', 0.0, True), ('feature_bound', 0.0, True),
                              ('bound_multiple', 1.0, True), ('state_bound', 0.0, False)):
        value = getattr(c, name)
        if isinstance(value, bool) or not isinstance(value, (int, float)) or \
                math.isnan(value) or not (value >= low if closed else value > low):
            raise ValueError(f'{name} must be a number {">=" if closed else ">"} {low} '
                             f'(inf allowed), got {value!r}')

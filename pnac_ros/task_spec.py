"""What the learner and the PD controller need to know about a simulated task."""

from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np


@dataclass(frozen=True)
class TaskSpec:
    """
    A control task: its simulator, the PD controller's features and the critic's features.

    The policy is a Gaussian linear (PD) controller a ~ N(K e(s), sigma^2) with the gain
    matrix K of shape (n_actions, n_features) flattened row-major into theta, in the order
    of gain_names. `features(obs)` is e(s) (errors and error rates, signed so that the
    action is K e); `baseline_features(obs)` is phi(s), the critic's state features.
    """

    name: str
    env_id: str
    make_env: Callable[..., object]
    gain_names: Sequence[str]
    n_actions: int
    n_features: int
    features: Callable[[np.ndarray], np.ndarray]
    baseline_features: Callable[[np.ndarray], np.ndarray]
    n_baseline: int
    sigma: float
    safe_region_file: str          # a file name in the package's config/ folder
    dt: float = 0.01               # s, the control period
    notes: dict = field(default_factory=dict)

    def __post_init__(self):
        if len(self.gain_names) != self.n_actions * self.n_features:
            raise ValueError(f'task {self.name}: {len(self.gain_names)} gain names for a '
                             f'{self.n_actions} x {self.n_features} gain matrix')

"""What the learner and the PD controller need to know about a task (no simulator here)."""

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from pnac_ros.core import GaussianLinearPolicy
from pnac_ros.core.array_types import ArrayLike, FloatArray


@dataclass(frozen=True)
class TaskSpec:
    """
    A control task: its simulator, the PD controller's features and the critic's features.

    The policy is a Gaussian linear (PD) controller a ~ N(K e(s), sigma^2) with the gain
    matrix K of shape (n_actions, n_features) flattened row-major into theta, in the order
    of gain_names. `features(obs)` is e(s) (errors and error rates, signed so that the
    action is K e); `baseline_features(obs)` is phi(s), the critic's state features.
    ``structure`` (optional) keeps only some entries of K as gains (flat row-major indices,
    in the order of gain_names; core.policy); the policy's sigma is the ``sigma`` parameter
    times ``sigma_weights`` (one per action; 1 by default). ``env_id`` names the simulator
    (pnac_ros.sims.make_env builds it with ``env_args``; nothing here imports a simulator).
    ``action_low`` and ``action_high`` (one per action, None: unbounded) are the limits the
    plant clips its commands to; the controller clamps every command to them and the policy
    scores a clamped draw as such (pnac_ros.core.clipped).
    ``command_topic`` and
    ``command_order`` are the plant's command interface (a Float64MultiArray per step).
    Shapes: obs (n_obs,) of the simulator, e(s) (n_features,), phi(s) (n_baseline,), an
    action (n_actions,); theta (len(gain_names),).
    """

    name: str
    env_id: str
    gain_names: Sequence[str]
    n_actions: int
    n_features: int
    features: Callable[[FloatArray], FloatArray]
    baseline_features: Callable[[FloatArray], FloatArray]
    n_baseline: int
    sigma: float
    safe_region_file: str          # a file name in the package's config/ folder
    dt: float = 0.01               # s, the control period
    notes: dict[str, str] = field(default_factory=dict)
    structure: tuple[int, ...] | None = None
    sigma_weights: tuple[float, ...] | None = None
    source: str = ''               # the task file it came from, '' for a built-in task
    command_topic: str = 'pnac/command'     # where the plant takes its commands
    # command data[k] = action[command_order[k]]; None: same
    command_order: tuple[int, ...] | None = None
    # a joint task's joints (the effort order of the action)
    joint_names: tuple[str, ...] | None = None
    reference_topic: str = ''      # a joint task's set-points from a JointState topic
    reward_topic: str = ''         # a joint task's rewards from a Float64 topic, not its cost
    env_args: tuple[Any, ...] = ()  # the simulator's positional arguments (a joint task: it)
    action_low: tuple[float, ...] | None = None     # the plant's limits, action order
    action_high: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        if self.structure is not None:
            if len(self.gain_names) != len(self.structure):
                raise ValueError(f'task {self.name}: {len(self.gain_names)} gain names for '
                                 f'{len(self.structure)} gains of the structure')
        elif len(self.gain_names) != self.n_actions * self.n_features:
            raise ValueError(f'task {self.name}: {len(self.gain_names)} gain names for a '
                             f'{self.n_actions} x {self.n_features} gain matrix')

    def make_policy(self, sigma: float) -> GaussianLinearPolicy:
        """Return the task's GaussianLinearPolicy with exploration sigma (the parameter)."""
        weights = np.ones(self.n_actions) if self.sigma_weights is None else np.asarray(
            self.sigma_weights, dtype=float)
        return GaussianLinearPolicy(self.n_actions, self.n_features, float(sigma) * weights,
                                    structure=self.structure, low=self.action_low,
                                    high=self.action_high)

    def command_data(self, action: ArrayLike) -> FloatArray:
        """Return the plant's command data (the layout of command_order) for an action."""
        action = np.asarray(action, dtype=float)
        return action if self.command_order is None else action[list(self.command_order)]

    def action_from_command(self, data: ArrayLike) -> FloatArray:
        """Return the action (task order) of the plant's command data; inverse of above."""
        data = np.asarray(data, dtype=float)
        if self.command_order is None or data.shape != (len(self.command_order),):
            return data             # a wrong length stays wrong: the caller rejects it
        action = np.empty_like(data)
        action[list(self.command_order)] = data
        return action

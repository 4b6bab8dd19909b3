"""
The transition stream of /pnac/step turned into NACAgent calls.

Message t of an episode carries a_{t-1}, r_{t-1} and s_t, so transition t-1 -> t is
complete (it needs a_t) when message t + 1 arrives; at a terminated message the last
transition is observed with done=True, at a truncated one with a_next=None, then
end_episode: exactly the agent calls of pnac_ros.experiment.trial, in the same order. The
learner node and ``pnac relearn`` (the same computation, offline, from a bag) share it.

Gains after an episode are tagged with the simulator's index of the next episode
(``episode=e+1`` after the final state of episode e; in an uninterrupted run that is the
agent's own episode count). A learner that joins in the middle of an episode (a restart
from a checkpoint) learns nothing from it but still answers its final state with its
current gains, so the simulator need not wait for it; it learns again from the next step 0.

Numerics are the agent's own (pnac_ros.core.numerics): a transition with non-finite or
out-of-bound values, or an update that would make the learner's state non-finite or too
large, is rejected and counted inside ``NACAgent`` (``agent.numerics``), not here, so this
stream and the in-process trial, which make the same agent calls, stay identical.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, cast, TYPE_CHECKING

from pnac_ros.wire.messages import StepRecord, tag

if TYPE_CHECKING:       # for the checker only: the wire contract imports no core module
    from pnac_ros.config.task_spec import TaskSpec
    from pnac_ros.core import ActorStep, NACAgent, SafeRegion

__all__ = ['TransitionLearner', 'publishable']


def publishable(region: SafeRegion, algorithm: str, theta: Any) -> bool:
    """Return True if the learner may publish `theta`: inside the region, or any with nac."""
    return algorithm == 'nac' or bool(region.contains(theta))


class TransitionLearner:
    """Feed decoded step records to an agent; say when new gains are due."""

    cur: tuple[Any, Any] | None         # (phi_t, e_t) of the latest state
    held: tuple[Any, Any, Any, float] | None    # (phi, e, a, r) of the transition waiting
    last_update: ActorStep | None
    skipped_steps: int
    repeated: int
    last_key: tuple[int, int] | None

    def __init__(self, agent: NACAgent, spec: TaskSpec,
                 on_begin: Callable[[], object] | None = None) -> None:
        self.agent, self.spec, self.on_begin = agent, spec, on_begin
        self.cur = self.held = None
        self.last_update = None         # the PolicyStep (or None) of the latest episode end
        self.skipping = False           # joined mid-episode: wait for the next step 0
        self.skipped_steps = self.repeated = 0
        self.last_key = None            # (episode, step) of the latest record

    def abort(self) -> None:
        """Drop the episode in progress (the agent learns nothing more from it)."""
        self.agent.abort_episode()
        self.cur = self.held = None

    def feed(self, rec: StepRecord) -> str | None:
        """
        Learn from one StepRecord; return the tag of gains to publish now, or None.

        Raises RuntimeError for a stream that breaks the episode structure (a new episode
        before the last one ended).
        """
        agent, spec = self.agent, self.spec
        key = (rec.episode, rec.step)
        if key == self.last_key:        # the simulator repeats a state for a new controller
            self.repeated += 1
            return None
        self.last_key = key
        if rec.has_action and self.cur is None:     # joined mid-episode: skip to its end
            self.skipping = True
            self.skipped_steps += 1
            self.last_update = None
            return tag('gains', episode=rec.episode + 1) if rec.final else None
        e2, phi2 = spec.features(rec.obs), spec.baseline_features(rec.obs)
        if not rec.has_action:                  # step 0: a new episode
            if agent.in_episode:
                raise RuntimeError(f'episode {agent.episode} had no final state')
            if self.on_begin is not None:
                self.on_begin()
            agent.begin_episode()
            self.cur, self.held, self.skipping = (phi2, e2), None, False
            return None
        a, r, updates = rec.action, rec.reward, []
        cur = cast('tuple[Any, Any]', self.cur)   # set: this episode's step 0 was fed
        if self.held is not None:               # a_{t-1} completes transition t-2 -> t-1
            updates.append(agent.observe(*self.held, *cur, a, done=False))
        phi, e = cur
        if rec.terminated:
            agent.observe(phi, e, a, r, done=True)
        elif rec.truncated:                     # no action for the last state
            agent.observe(phi, e, a, r, phi2, e2, None, done=False)
        else:
            self.held, self.cur = (phi, e, a, r), (phi2, e2)
            if any(u is not None for u in updates):     # update_every > 0: publish now
                return tag('gains', transition=agent.steps)
            return None
        self.last_update = agent.end_episode()
        self.cur = self.held = None
        return tag('gains', episode=rec.episode + 1)

"""Episode returns from the /pnac/step stream (monitor, Foxglove bridge, operator services)."""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:       # for the checker only: this module imports no message package
    from pnac_ros.wire.messages import StepRecord

__all__ = ['EpisodeReturn']


class EpisodeReturn:
    """
    Sum the rewards of one episode's /pnac/step records; the return at its final state.

    An episode counts from its first state (``has_action`` false) on: a reader that joins in
    the middle of an episode reports nothing for it. A state published again (the same
    episode and step as the last one) is not counted twice.
    """

    episode: int | None
    value: float
    last: tuple[int, int] | None

    def __init__(self) -> None:
        self.episode, self.value, self.last = None, 0.0, None

    def add(self, rec: StepRecord) -> float | None:
        """Account the StepRecord `rec`; return the episode's return at its final state."""
        if (rec.episode, rec.step) == self.last:
            return None                 # published again (a lost sample, a new reader)
        self.last = (rec.episode, rec.step)
        if not rec.has_action:
            self.episode, self.value = rec.episode, 0.0
            return None
        if self.episode != rec.episode:
            return None                 # joined in the middle of this episode
        self.value += rec.reward
        if rec.final:
            self.episode = None
            return self.value
        return None

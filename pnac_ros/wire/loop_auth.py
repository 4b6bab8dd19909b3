"""
The whole control loop under the run's key: states, commands and applied gains signed.

With authentication on (a ``gains_key_file``), every message of the loop carries an
HMAC-SHA256 code under the run's key (pnac_ros.wire.gains_auth), and every reader takes
only messages of the kind it expects whose code verifies:

- /pnac/step (simulator): ``header.frame_id`` is ``step mac=HEX``, the code over the whole
  ``position`` array (episode, step, reward, flags, action, observation);
- /pnac/command and a joint task's plant topic (controller): the tag ``command episode=E
  step=S mac=HEX`` (``command safe=1 ...`` for the safe command), over the values sent on
  that topic;
- /pnac/applied_gains (controller): ``applied episode=k seq=S mac=HEX`` over the gains.

A state, command or answer that does not verify is foreign: counted by the reader, never
acted on. Within a run a valid message replayed later is refused by its order: a reader
takes a state only if its (episode, step) is not older than the last one it took
(``StateOrder``; the same state again is the simulator's repeat for a new controller),
the simulator applies only the command tagged for the state it waits for (lock-step) or
not older than the last applied (real time).
"""

from __future__ import annotations

from typing import Any, TYPE_CHECKING

from pnac_ros.wire.gains_auth import split_mac

if TYPE_CHECKING:
    from pnac_ros.wire.gains_auth import GainsKey

__all__ = ['STEP_KIND', 'StateOrder', 'sign_array', 'sign_step', 'step_authentic']

STEP_KIND = 'step'


def sign_array(key: GainsKey | None, msg: Any) -> Any:
    """Sign a tagged Float64MultiArray in place (its tag's code over its data); return it."""
    if key is not None:
        dim = msg.layout.dim[0]
        dim.label = key.sign(split_mac(dim.label)[0], msg.data)
    return msg


def sign_step(key: GainsKey | None, msg: Any) -> Any:
    """Sign a /pnac/step JointState in place (``header.frame_id``); return it."""
    if key is not None:
        msg.header.frame_id = key.sign(STEP_KIND, msg.position)
    return msg


def step_authentic(key: GainsKey, frame_id: str, values: Any) -> bool:
    """Return True if a /pnac/step's ``frame_id`` is a valid code for its position values."""
    return key.verify(frame_id, values, STEP_KIND)


class StateOrder:
    """Refuse states older than the newest one taken (a replay within the run)."""

    def __init__(self) -> None:
        self.last: tuple[int, int] | None = None

    def take(self, episode: int, step: int) -> bool:
        """Return True (and remember it) if (episode, step) is not older than the last."""
        key = (int(episode), int(step))
        if self.last is not None and key < self.last:
            return False
        self.last = key
        return True

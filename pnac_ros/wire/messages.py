"""
Conversions between the pnac_ros topics (standard message types only) and numpy.

/pnac/step (sensor_msgs/JointState) is the transition record: ``name`` labels the values in
``position``: ``STEP_FIELDS``, then ``action_0..`` (the action applied over the step that led
to this state, with ``reward`` that step's reward; zeros and has_action = 0 at step 0), then
``obs_0..`` (the full observation). Float64MultiArray messages carry one dimension whose
label is a tag, ``'<kind> key=value ...'``: ``gains episode=3`` is the learner's gains after
3 episodes, ``applied episode=3`` the controller's answer to it, ``command episode=3
step=17`` the action for that state. Messages without a tag (other publishers) are still
valid arrays; the tags only let the lock-step protocol pair answers with requests.
Every field is ``key=integer``: a deployment test's gains carry ``certify=1 test=j pair=i
candidate=1|0`` and, noise-free, ``noise=0`` (the controller then applies the mean action);
/pnac/deployment's tag is ``deployment tests=T ...`` (pnac_ros.wire.certificates).
"""

from __future__ import annotations

from array import array
from collections.abc import Iterable, Sequence
from typing import Any, NamedTuple, TYPE_CHECKING

from builtin_interfaces.msg import Time
import numpy as np
from pnac_ros.wire.tags import parse_label
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, MultiArrayLayout

if TYPE_CHECKING:       # for the checker only: the wire contract imports no core module
    from pnac_ros.core import SafeRegion
    from pnac_ros.core.array_types import ArrayLike, FloatArray

__all__ = ['JOINTS', 'JointStateEncoder', 'STEP_FIELDS', 'StepDecoder', 'StepEncoder',
           'StepRecord', 'array_message', 'label_of', 'parameter_value', 'parse_label',
           'parse_tag', 'positions_by_name', 'region_from_message', 'region_message',
           'stamp_ns', 'step_names', 'tag', 'time_msg']

STEP_FIELDS = ('episode', 'step', 'reward', 'terminated', 'truncated', 'fell', 'has_action')
# /joint_states per task: (joint name, index of its position, index of its velocity in obs).
JOINTS = {'ubot': (('pitch', 0, 1), ('arm', 3, 4)),
          'arm': (('shoulder', 0, 2), ('elbow', 1, 3))}
_N = len(STEP_FIELDS)


def time_msg(nanoseconds: int) -> Any:
    """Return a builtin_interfaces/Time for an integer number of nanoseconds."""
    return Time(sec=int(nanoseconds // 1_000_000_000), nanosec=int(nanoseconds % 1_000_000_000))


def stamp_ns(stamp: Any) -> int:
    """Return the integer nanoseconds of a builtin_interfaces/Time (time_msg's inverse)."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def parameter_value(pv: Any) -> Any:
    """Return an rcl_interfaces/ParameterValue's bool, int, float or str (None: other)."""
    # rcl_interfaces/msg/ParameterType: 1 bool, 2 integer, 3 double, 4 string
    return {1: pv.bool_value, 2: pv.integer_value, 3: pv.double_value,
            4: pv.string_value}.get(pv.type)


def step_names(n_actions: int, n_obs: int) -> list[str]:
    """Return the ``name`` list of a /pnac/step message."""
    return (list(STEP_FIELDS) + [f'action_{i}' for i in range(n_actions)]
            + [f'obs_{i}' for i in range(n_obs)])


class StepRecord(NamedTuple):
    """One decoded /pnac/step message: action (n_actions,), obs (n_obs,)."""

    episode: int
    step: int
    reward: float
    terminated: bool
    truncated: bool
    fell: bool
    has_action: bool
    action: FloatArray
    obs: FloatArray

    @property
    def final(self) -> bool:
        """Return True for a terminated or truncated state (no action is drawn for it)."""
        return self.terminated or self.truncated


def _doubles(*parts: FloatArray | Iterable[float]) -> array[float]:
    """Return an array('d') of scalars and float64 arrays, in order (no per-element checks)."""
    out = array('d')
    for part in parts:
        if isinstance(part, np.ndarray):
            out.frombytes(np.ascontiguousarray(part, dtype=float).tobytes())
        else:
            out.extend(part)
    return out


class StepEncoder:
    """Fill one reusable /pnac/step message; ``name`` is set once."""

    def __init__(self, names: Iterable[str], frame_id: str = '') -> None:
        self.msg = JointState()
        self.msg.name = list(names)
        self.msg.header.frame_id = frame_id

    def encode(self, stamp: Any, episode: int, step: int, reward: float,
               flags: Iterable[bool], action: ArrayLike, obs: ArrayLike) -> Any:
        """Return the message for one state; flags = (terminated, truncated, fell, has_action)."""
        self.msg.header.stamp = stamp
        self.msg.position = _doubles((float(episode), float(step), float(reward)),
                                     [float(f) for f in flags], np.asarray(action, float),
                                     np.asarray(obs, float))
        return self.msg


class StepDecoder:
    """Decode /pnac/step messages; the layout is read from ``name`` and cached."""

    _names: list[str] | None
    _n_act: int

    def __init__(self, n_actions: int | None = None) -> None:
        self.n_actions = n_actions
        self._names = None

    def _layout(self, names: Iterable[str]) -> None:
        names = list(names)
        if tuple(names[:_N]) != STEP_FIELDS:
            raise ValueError(f'/pnac/step: names must start with {list(STEP_FIELDS)}')
        n_act = sum(1 for n in names if n.startswith('action_'))
        n_obs = len(names) - _N - n_act
        if names != step_names(n_act, n_obs):
            raise ValueError('/pnac/step: names must be the fields, action_0.., obs_0..')
        if self.n_actions is not None and n_act != self.n_actions:
            raise ValueError(f'/pnac/step: {n_act} actions, the task has {self.n_actions}')
        self._names, self._n_act = names, n_act

    def decode(self, msg: Any) -> StepRecord:
        """Return the StepRecord of `msg` (ValueError if its layout is not a step record)."""
        if self._names is None or list(msg.name) != self._names:
            self._layout(msg.name)          # a new layout (another writer?) is checked
        v = np.frombuffer(msg.position, dtype=float) if isinstance(msg.position, array) \
            else np.array(msg.position, dtype=float)
        if v.shape != (len(self._names),):      # type: ignore[arg-type]  # set by _layout
            raise ValueError('/pnac/step: position and name differ in length')
        return self.record(v)

    def record(self, v: FloatArray) -> StepRecord:
        """Return the StepRecord of the values ``v`` of a message whose layout was checked."""
        k = _N + self._n_act
        return StepRecord(int(v[0]), int(v[1]), float(v[2]), v[3] != 0.0, v[4] != 0.0,
                          v[5] != 0.0, v[6] != 0.0, v[_N:k], v[k:])


class JointStateEncoder:
    """
    Fill one reusable /joint_states message of a task from observations.

    A joint task (``joint_names``) observes (q, qdot, ...): positions first, then rates.
    """

    def __init__(self, task: str, joint_names: Sequence[str] | None = None) -> None:
        joints: tuple[tuple[str, int, int], ...] = JOINTS.get(task, ())
        if joint_names:
            n = len(joint_names)
            joints = tuple((name, i, n + i) for i, name in enumerate(joint_names))
        self.msg = JointState()
        self.msg.name = [j[0] for j in joints]
        self._pos = [j[1] for j in joints]
        self._vel = [j[2] for j in joints]

    def encode(self, stamp: Any, obs: ArrayLike) -> Any:
        """Return the message for observation `obs`."""
        self.msg.header.stamp = stamp
        self.msg.position = _doubles(np.asarray(obs, float)[self._pos])
        self.msg.velocity = _doubles(np.asarray(obs, float)[self._vel])
        return self.msg


def positions_by_name(msg: Any, names: Iterable[str]) -> FloatArray:
    """Return the positions of joints `names` from a JointState (ValueError naming a gap)."""
    index = {name: i for i, name in enumerate(msg.name)}
    missing = [n for n in names if n not in index]
    if missing or len(msg.position) != len(msg.name):
        raise ValueError(f'no position for joint {missing[0]!r}' if missing else
                         'name and position differ in length')
    return np.array([msg.position[index[n]] for n in names], dtype=float)


def tag(kind: str, **fields: int) -> str:
    """Return a tag string, e.g. 'gains episode=3' for kind 'gains' and episode=3."""
    return ' '.join([kind] + [f'{k}={int(v)}' for k, v in fields.items()])


def label_of(msg: Any) -> str:
    """Return a Float64MultiArray's tag: its first dimension's label ('' without one)."""
    return msg.layout.dim[0].label if msg.layout.dim else ''


def parse_tag(msg: Any) -> tuple[str, dict[str, int]]:
    """Return (kind, {key: int}) of a Float64MultiArray's tag; ('', {}) without one."""
    return parse_label(label_of(msg))


def array_message(values: ArrayLike, label: str = '', msg: Any = None) -> Any:
    """
    Return a one-dimensional Float64MultiArray whose dimension is labelled `label`.

    Pass a message made by an earlier call as `msg` to refill it instead of building one.
    """
    data = _doubles(np.asarray(values, dtype=float).ravel())
    n = len(data)
    if msg is None:
        msg = Float64MultiArray(layout=MultiArrayLayout(dim=[MultiArrayDimension()],
                                                        data_offset=0))
    dim = msg.layout.dim[0]
    dim.label, dim.size, dim.stride = label, n, n
    msg.data = data
    return msg


def region_message(region: SafeRegion) -> Any:
    """Return [A | b] as a rows x cols Float64MultiArray (dims 'rows' and 'cols')."""
    m = region.matrix()
    rows, cols = m.shape
    layout = MultiArrayLayout(dim=[MultiArrayDimension(label='rows', size=rows,
                                                       stride=rows * cols),
                                   MultiArrayDimension(label='cols', size=cols, stride=cols)],
                              data_offset=0)
    return Float64MultiArray(layout=layout, data=[float(x) for x in m.ravel()])


def region_from_message(msg: Any) -> tuple[FloatArray, FloatArray]:
    """
    Return (A, b) from a /pnac/safe_region message: A (rows, cols - 1), b (rows,).

    ValueError for a message that is not one (its dimensions, or values that do not fill
    them or are not finite): the topic is not signed, and anyone may publish on it.
    """
    dims = {d.label: d.size for d in msg.layout.dim}
    try:
        rows, cols = int(dims['rows']), int(dims['cols'])
        m = np.array(msg.data, dtype=float).reshape(rows, cols)
    except (KeyError, ValueError, TypeError) as exc:
        raise ValueError(f'not a /pnac/safe_region message ({len(msg.data)} values, '
                         f'dimensions {sorted(dims)[:4]}): {exc!r}') from None
    if rows < 1 or cols < 2 or not np.all(np.isfinite(m)):
        raise ValueError(f'not a /pnac/safe_region message ({rows} rows, {cols} columns, '
                         'finite values needed)')
    return m[:, :-1], m[:, -1]

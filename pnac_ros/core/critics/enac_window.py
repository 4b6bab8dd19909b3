"""
The eNAC critic's window of episodes: its arrays, appended to, re-scored and saved.

A ``Window`` is never written into: ``append`` and ``moved`` return a new one, so the
critic's update transaction (pnac_ros.core.critics.base) can keep the old one by reference.
Per episode i (pnac_ros.core.critics.enac gives the maths): Psi_i = sum_t gamma^t psi_t and
Psi1_i = sum_t psi_t at the current theta, M_i = sum_t gamma^t F_t, M1_i = sum_t F_t,
``known`` (its sums allow re-scoring), log rho_i, R_i, phi(s_0i), the Fisher sums S_i, N_i.
"""

from dataclasses import dataclass, fields, replace

import numpy as np
from pnac_ros.core.array_types import FloatArray, State, StateIn
from pnac_ros.core.critics.base import StateArrays

__all__ = ['Window']

# The per-episode arrays, in the order of the dataclass, with their shape after k.
_NAMES = ('Psi', 'Psi1', 'M', 'M1', 'known', 'logw', 'R', 'Phi0', 'S', 'N')


@dataclass(frozen=True)
class Window:
    """
    The window's arrays, one row per episode (module doc).

    Shapes: Psi, Psi1 (k, n), M, M1 (k, n, n), known, logw, R, N (k,), Phi0 (k, n_phi),
    S (k, m, m).
    """

    Psi: FloatArray
    Psi1: FloatArray
    M: FloatArray
    M1: FloatArray
    known: FloatArray           # 1.0: re-scorable, 0.0: not (dropped at a step)
    logw: FloatArray
    R: FloatArray
    Phi0: FloatArray
    S: FloatArray
    N: FloatArray

    @classmethod
    def empty(cls, n: int, m: int, n_phi: int = 0) -> 'Window':
        """Return an empty window for n parameters and Fisher sums of side m."""
        shapes = {'Psi': (0, n), 'Psi1': (0, n), 'M': (0, n, n), 'M1': (0, n, n),
                  'known': (0,), 'logw': (0,), 'R': (0,), 'Phi0': (0, n_phi),
                  'S': (0, m, m), 'N': (0,)}
        return cls(**{name: np.zeros(shapes[name]) for name in _NAMES})

    def append(self, window: int, Psi: FloatArray, Psi1: FloatArray, M: FloatArray,
               M1: FloatArray, known: bool, R: float, phi0: FloatArray, S: FloatArray,
               N: float) -> 'Window':
        """Return the window with one episode more (at log rho 0), the oldest beyond out."""
        old = max(0, len(self.R) + 1 - window)
        phi0 = np.asarray(phi0, dtype=float)
        Phi0 = self.Phi0 if len(self.R) else np.zeros((0, len(phi0)))
        new = {'Psi': Psi, 'Psi1': Psi1, 'M': M, 'M1': M1, 'known': float(known),
               'logw': 0.0, 'R': R, 'Phi0': phi0, 'S': S, 'N': N}
        cur = {'Phi0': Phi0}
        return replace(self, **{k: np.concatenate([cur.get(k, getattr(self, k))[old:],
                                                   np.asarray(v, dtype=float)[None]])
                                for k, v in new.items()})

    def moved(self, d: FloatArray, log_drop: float) -> 'Window | None':
        """
        Return the window re-scored for theta + d (n,), or None if nothing survives.

        log rho_i += Psi1_i^T d - d^T M1_i d / 2; Psi1_i -= M1_i d, Psi_i -= M_i d; an
        episode not re-scorable, or whose log rho falls below ``log_drop``, leaves.
        """
        if not len(self.R):
            return None
        M1d = self.M1 @ d
        logw = self.logw + self.Psi1 @ d - 0.5 * (M1d @ d)
        keep = (self.known > 0.0) & (logw >= log_drop) & np.isfinite(logw)
        if not np.any(keep):
            return None
        out = replace(self, Psi=self.Psi - self.M @ d, Psi1=self.Psi1 - M1d, logw=logw)
        return replace(out, **{k: getattr(out, k)[keep] for k in _NAMES})

    def state_arrays(self) -> StateArrays:
        """Return (name, array, scale) of every array (base.Critic._state)."""
        n = max(1.0, float(np.max(self.N))) if len(self.N) else 1.0
        return [('Psi', self.Psi, 1.0), ('Psi1', self.Psi1, 1.0), ('M', self.M, n),
                ('M1', self.M1, n), ('logw', self.logw, 1.0), ('R', self.R, 1.0),
                ('S', self.S, n), ('N', self.N, 1.0), ('Phi0', self.Phi0, 1.0)]

    def state_dict(self) -> State:
        """Return copies of every array."""
        return {f.name: getattr(self, f.name).copy() for f in fields(self)}

    @classmethod
    def from_state(cls, state: StateIn, n: int, m: int, window: int) -> 'Window':
        """
        Return the window of ``state_dict`` output, checked; ValueError if malformed.

        A state without the re-scoring arrays (saved before they existed) loads as not
        re-scorable: its episodes count until the next step, then leave.
        """
        R = np.array(state['R'], dtype=float)
        k = len(R)
        Psi = np.array(state['Psi'], dtype=float).reshape(k, n)
        Phi0 = np.array(state['Phi0'], dtype=float)
        Phi0 = Phi0.reshape(k, -1) if k else np.zeros((0, Phi0.shape[-1] if Phi0.ndim else 0))
        got = {'Psi': Psi, 'R': R, 'Phi0': Phi0,
               'S': np.array(state['S'], dtype=float).reshape(k, m, m),
               'N': np.array(state['N'], dtype=float)}
        rescore = all(key in state for key in ('Psi1', 'M', 'M1', 'known', 'logw'))
        defaults = {'Psi1': Psi.copy(), 'M': np.zeros((k, n, n)), 'M1': np.zeros((k, n, n)),
                    'known': np.zeros(k), 'logw': np.zeros(k)}
        shapes = {'Psi1': (k, n), 'M': (k, n, n), 'M1': (k, n, n), 'known': (k,),
                  'logw': (k,)}
        for key, shape in shapes.items():
            got[key] = (np.array(state[key], dtype=float).reshape(shape) if rescore
                        else defaults[key])
        if got['N'].shape != (k,) or k > window or not all(
                np.all(np.isfinite(x)) for x in got.values()):
            raise ValueError('state window of the enac critic is malformed or too long')
        return cls(**got)

"""
Hill-type muscles for the planar shoulder/elbow arm, vectorised over the six muscles.

Sign conventions.  Joint angles q = (phi1, phi2): shoulder and elbow flexion positive (rad).
A muscle force F >= 0 is tensile.  Moment arm r_ij > 0 means muscle i flexes joint j, so
the musculotendon length is l_mt = l_ref - R (q - q_ref), its lengthening speed is
-R dq, and the joint torques are tau = R^T F (positive = flexing).

Model (rigid tendon, no pennation; normalised fibre length l = l_mt / L0 - offset, l = 1 at
q_ref; normalised lengthening speed v = -(R dq)_i / (vmax L0_i), v < 0 = shortening):
    activation  da/dt = (u - a) / tau,  tau = tau_act if u > a else tau_deact, solved
                exactly over a step with u held: a+ = u + (a - u) exp(-dt / tau)
    force       F = Fmax (a f_L(l) f_V(v) + f_PE(l))
    f_L(l)      = exp(-(l - 1)^2 / gamma)                              (Gaussian)
    f_V(v)      = (1 + v) / (1 - v / A_f)       for -1 <= v <= 0    (Hill hyperbola)
                = (1 + F_len v / c) / (1 + v / c)   for v > 0       (eccentric branch,
                  rising to F_len, slope at v = 0 `ECC_SLOPE_RATIO` times the concentric one)
    f_PE(l)     = (exp(k_PE (l - 1) / e0) - 1) / (exp(k_PE) - 1) for l > 1, else 0

Table of every number (muscle order as `MUSCLES`):

========== ===================== ======= ====== ================ ========================
muscle     role                  Fmax N  L0 m   r (sh, el) m     Fmax and L0 from [H]
========== ===================== ======= ====== ================ ========================
delt_ant   shoulder flexor       1142.6  0.0976 +0.0536, 0       DELT1
delt_post  shoulder extensor     259.9   0.1367 -0.0536, 0       DELT3
brachialis elbow flexor          987.26  0.0858 0, +0.0316       BRA
tri_short  elbow extensor        1248.6  0.1138 0, -0.0267       TRIlat + TRImed
biceps     biarticular flexor    1059.86 0.1224 +0.0386, +0.0427 BIClong + BICshort
tri_long   biarticular extensor  798.52  0.1340 -0.0388, -0.0300 TRIlong
========== ===================== ======= ====== ================ ========================

Fmax, L0: the healthy-adult upper-limb model [H].  A lumped muscle sums the Fmax of its
heads and takes their Fmax-weighted mean L0; the monoarticular elbow extensor ("triceps
short head" in the paper's figure 2a) lumps the lateral and medial heads.  The BRA, TRIlat,
TRImed, BIClong, BICshort and TRIlong values are those of OpenSim's arm26 model (adapted
from [H]); the deltoid values (DELT1 anterior, DELT3 posterior) are quoted from [H]'s
table from memory, not re-checked here.  Stimulated paralysed muscle is usually weaker
(disuse atrophy): `strength` scales every Fmax (1.0 = the table).  Moment arms r: the
notes' table (J Neurosci 2009, 29(40):12606, table 1), constant over the motion.

=================== ======= ===============================================================
parameter           value   source
=================== ======= ===============================================================
tau_act, tau_deact  15, 50 ms  [T] (young adults; its activation-dependent scaling omitted)
gamma (f_L width)   0.45    [T]
k_PE, e0 (passive)  4, 0.6  [T] (young adults: passive force = Fmax at 60 % strain)
vmax                10 L0/s [T] (young adults)
A_f (Hill shape)    0.25    [T]
F_len (eccentric)   1.4     [T] (plateau of the eccentric branch in Fmax; 1.3-1.8 is common)
ECC_SLOPE_RATIO     2       eccentric / concentric slope of f_V at v = 0 (Katz 1939 found
                            the eccentric slope steeper; 2 as in van Soest & Bobbert 1993)
q_ref               (0.75, 1.20) rad  posture with l = 1 for every muscle (centre of the
                            arm's workspace; a modelling choice, no source)
=================== ======= ===============================================================

[H] Holzbaur, Murray, Delp (2005) Ann Biomed Eng 33:829-840.  [T] Thelen (2003) J Biomech
Eng 125:70-77.  The tendon is rigid and pennation ignored: with constant moment arms a
tendon would only rescale the fibre excursion, and the rigid tendon keeps a step cheap.
"""

from dataclasses import dataclass, field
import math

import numpy as np
from pnac_ros.config.builtin_tasks import MUSCLES, SHOULDER_MUSCLES

__all__ = ['MUSCLES', 'MuscleModel', 'MuscleParams', 'SHOULDER_MUSCLES', 'force_length',
           'force_velocity', 'passive_force']


def _table(*rows):
    return field(default_factory=lambda: np.array(rows, dtype=float))


@dataclass
class MuscleParams:
    """The numbers of the module table (SI units); arrays in the order of MUSCLES."""

    f_max: np.ndarray = _table(1142.6, 259.9, 987.26, 1248.6, 1059.86, 798.52)
    l_opt: np.ndarray = _table(0.0976, 0.1367, 0.0858, 0.1138, 0.1224, 0.134)
    moment_arms: np.ndarray = _table((0.0536, 0.0), (-0.0536, 0.0), (0.0, 0.0316),
                                     (0.0, -0.0267), (0.0386, 0.0427), (-0.0388, -0.0300))
    q_ref: np.ndarray = _table(0.75, 1.20)
    tau_act: float = 0.015
    tau_deact: float = 0.050
    gamma: float = 0.45
    k_pe: float = 4.0
    e0: float = 0.6
    v_max: float = 10.0          # in optimal fibre lengths per second
    a_f: float = 0.25
    f_len: float = 1.4
    ecc_slope_ratio: float = 2.0
    strength: float = 1.0


def _fv_coefficients(p):
    """Return (alpha, beta) pairs [concentric, eccentric] with f_V = (1 + alpha v)/(1 + beta v)."""
    conc_slope = 1.0 + 1.0 / p.a_f
    c = (p.f_len - 1.0) / (p.ecc_slope_ratio * conc_slope)
    return np.array((1.0, p.f_len / c)), np.array((-1.0 / p.a_f, 1.0 / c))


def force_length(length, p=None):
    """Return the active force-length factor f_L at normalised fibre length(s)."""
    p = p or MuscleParams()
    d = np.asarray(length, dtype=float) - 1.0
    return np.exp(-d * d / p.gamma)


def force_velocity(v, p=None):
    """Return f_V at normalised lengthening speed v (v < 0 shortening; 0 at v <= -1)."""
    p = p or MuscleParams()
    alpha, beta = _fv_coefficients(p)
    v = np.maximum(np.asarray(v, dtype=float), -1.0)
    ecc = (v > 0).astype(int)
    return (1.0 + alpha[ecc] * v) / (1.0 + beta[ecc] * v)


def passive_force(length, p=None):
    """Return the passive force-length factor f_PE (zero at and below length 1)."""
    p = p or MuscleParams()
    d = np.maximum(np.asarray(length, dtype=float) - 1.0, 0.0)
    return (np.exp(p.k_pe * d / p.e0) - 1.0) / math.expm1(p.k_pe)


class MuscleModel:
    """
    Six Hill-type muscles on constant moment arms, stepped at a fixed control period dt.

    `step(u, x)` advances the activations over one period with the stimulation u held, and
    returns the muscle forces F (N), the joint torques tau = R^T F (N m) and the damping
    matrix D = d tau / d dq (negative semi-definite) at the new activation and the joint
    state x, which a caller may use for a linearly implicit (backward-in-velocity) torque.
    """

    def __init__(self, dt, params=None):
        self.dt = float(dt)
        self.params = p = params or MuscleParams()
        n = len(MUSCLES)
        self.R = np.array(p.moment_arms, dtype=float)
        self.f_max = p.strength * np.array(p.f_max, dtype=float)
        self.q_ref = np.array(p.q_ref, dtype=float)
        l_opt = np.array(p.l_opt, dtype=float)
        zeros = np.zeros((n, 2))
        # over the state x = (q1, q2, dq1, dq2): l - 1 = _len @ x + _len0, v = _vel @ x
        self._len = np.hstack((-self.R / l_opt[:, None], zeros))
        self._len0 = self.R @ self.q_ref / l_opt
        self._vel = np.hstack((zeros, -self.R / (p.v_max * l_opt)[:, None]))
        # D = d tau / d dq, flattened (d11, d12, d21, d22) = k @ _rr, k = dF / dv per f_V'
        self._rr = -np.einsum('ij,ik->ijk', self.R, self.R).reshape(n, 4) / (
            p.v_max * l_opt)[:, None]
        self._decay = (np.full(n, math.exp(-self.dt / p.tau_act)),
                       np.full(n, math.exp(-self.dt / p.tau_deact)))
        alpha, beta = _fv_coefficients(p)
        # np.where(lengthening, *pair): (eccentric, concentric) coefficients
        self._alpha = (np.full(n, alpha[1]), np.full(n, alpha[0]))
        self._beta = (np.full(n, beta[1]), np.full(n, beta[0]))
        self._pe_gain = np.full(n, p.k_pe / p.e0)
        self._pe_max = self.f_max / math.expm1(p.k_pe)
        self._gamma = np.full(n, -1.0 / p.gamma)
        self._zero, self._one, self._low = np.zeros(n), np.ones(n), np.full(n, -1.0)
        self.activation = np.zeros(n)

    def reset(self, activation=0.0):
        """Set every activation (default: relaxed, zero)."""
        self.activation = np.full(len(MUSCLES), float(activation))

    def fibre_lengths(self, q):
        """Return the normalised fibre lengths l at joint angles q."""
        x = np.concatenate((np.asarray(q, dtype=float), (0.0, 0.0)))
        return 1.0 + self._len @ x + self._len0

    def step(self, u, x):
        """
        Advance the activations over dt with stimulation u in [0, 1]; return (F, tau, D).

        x = (phi1, phi2, dphi1, dphi2) is the joint state.  F (6,) in N, tau = R^T F (2,)
        in N m and D = d tau / d dq flattened as (d11, d12, d21, d22) in N m s / rad, all
        at the new activation.
        """
        a = self.activation
        a = u + (a - u) * np.where(u > a, *self._decay)
        self.activation = a
        d = np.dot(self._len, x) + self._len0                       # l - 1
        v = np.maximum(np.dot(self._vel, x), self._low)
        ecc = v > self._zero
        alpha, beta = np.where(ecc, *self._alpha), np.where(ecc, *self._beta)
        den = self._one + beta * v
        active = self.f_max * a * np.exp(d * d * self._gamma)
        F = active * (self._one + alpha * v) / den + self._pe_max * np.expm1(
            self._pe_gain * np.maximum(d, self._zero))
        return F, np.dot(F, self.R), np.dot(active * (alpha - beta) / (den * den), self._rr)

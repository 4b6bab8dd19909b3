"""
What each critic converges to at gamma < 1 on the finite MDP of test_critic.py, exactly.

g_t = E[psi_t Q_t(s_t, a_t)] and F_t = E[psi_t psi_t^T] by enumeration (test_critic's
exact_quantities; Q_t is the discounted return from step t of the horizon-H MDP). Then

    enac   (sum_t gamma^2t F_t)^-1 sum_t gamma^2t g_t   (summed discounted score and return)
    npg    (sum_t F_t)^-1 sum_t g_t                     (reward-to-go, every step alike)
    lstd   [v; w] = A^-1 b with A = E[sum_t z_t (x_t - gamma xtilde_t)^T], b = E[sum_t z_t r_t]
           (lambda = 1, z_t = sum_{s<=t} x_s, x = [phi; psi], xtilde_t = [phi(s_{t+1}); 0]):
           its TD fixed point, by a forward recursion of m_t(s, a) = E[z_t 1{s_t = s, a_t = a}]

and the natural gradient of J_gamma, G_gamma^-1 grad J_gamma, that only the unbiased
NAC-Sarsa reaches (test_critic.py).
"""

import numpy as np
from test_critic import exact_quantities, H, P, policy_table, R, S


def targets(theta, gamma):
    """Return {name: w} of the three episodic critics and 'natural' at (theta, gamma)."""
    pi, psi = policy_table(theta)
    _, _, _, d, w_natural, w_npg = exact_quantities(theta, gamma)
    Q = [None] * H
    V = np.zeros(S)
    for t in reversed(range(H)):
        Q[t] = R + (gamma * P @ V if t < H - 1 else 0.0)
        V = (pi * Q[t]).sum(axis=1)
    g = [np.einsum('s,sa,sad,sa->d', d[t], pi, psi, Q[t]) for t in range(H)]
    F = [np.einsum('s,sa,sad,sae->de', d[t], pi, psi, psi) for t in range(H)]
    w_enac = np.linalg.solve(sum(gamma ** (2 * t) * F[t] for t in range(H)),
                             sum(gamma ** (2 * t) * g[t] for t in range(H)))
    return {'enac': w_enac, 'npg': w_npg, 'lstd': _lstd(pi, psi, d, gamma),
            'natural': w_natural}


def _lstd(pi, psi, d, gamma):
    n = psi.shape[-1]
    phi = np.eye(S)
    x = np.concatenate([np.broadcast_to(phi[:, None, :], (S, 2, S)), psi], axis=2)   # S x A x D
    D = S + n
    A, b = np.zeros((D, D)), np.zeros(D)
    m = np.zeros((S, 2, D))                     # E[z_t 1{s_t = s, a_t = a}]
    p_sa = np.zeros((S, 2))
    for t in range(H):
        if t == 0:
            p_sa = d[0][:, None] * pi
            m = p_sa[:, :, None] * x
        else:
            flow = np.einsum('sad,sap->pd', m, P)                # E[z_{t-1} 1{s_t = p}]
            p_sa = d[t][:, None] * pi
            m = flow[:, None, :] * pi[:, :, None] + p_sa[:, :, None] * x
        nxt = np.zeros((S, 2, D))
        if t < H - 1:
            nxt[:, :, :S] = np.einsum('sap,pk->sak', P, phi)    # E[xtilde_t | s_t, a_t]
        A += np.einsum('sad,sae->de', m, x - gamma * nxt)
        b += np.einsum('sad,sa->d', m, R)
    return np.linalg.solve(A, b)[S:]

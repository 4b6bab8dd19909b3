"""
A 2-state linear plant under the Gaussian PD policy, with its objective known exactly.

x = (position, velocity), x_{t+1} = Ad x_t + Bd u_t + w_t, w_t ~ N(0, W); x_0 ~ N(0, S0);
u_t ~ N(K e_t, sigma^2) with e_t = x_t and K = theta (1 x 2, the two PD gains);
r_t = -(x_t^T Q x_t + rho u_t^2), episodes of H steps.

With Sigma_t = E[x_t x_t^T] (Sigma_{t+1} = Acl Sigma_t Acl^T + sigma^2 Bd Bd^T + W,
Acl = Ad + Bd K), E[r_t] = -(tr(Q Sigma_t) + rho (K Sigma_t K^T + sigma^2)), so
J_gamma(K) = sum_t gamma^t E[r_t] is exact; grad J by central differences of that exact
function. The per-step Fisher is F_t = E[psi psi^T] = Sigma_t / sigma^2, so the natural
gradients are F^-1 grad J with F = sum_t F_t (the episode return, gamma = 1) and
G_gamma^-1 grad J_gamma with G_gamma = sum_t gamma^t F_t (the discounted return).
"""

import numpy as np
from pnac_ros.core import Episode, GaussianLinearPolicy

DT = 0.1
AD = np.array([[1.0, DT], [0.0, 0.98]])
BD = np.array([0.0, DT])
W = np.diag([1e-4, 4e-3])
S0 = np.diag([1.0, 0.02])               # start far out in position, nearly at rest
Q = np.diag([1.0, 0.05])
RHO = 0.01
H = 40
SIGMA = 1.0
THETA = np.array([-2.0, -1.0])          # a stabilising but sluggish start
POLICY = GaussianLinearPolicy(1, 2, SIGMA)


def covariances(theta):
    """Return Sigma_t for t = 0 .. H-1."""
    Acl = AD + np.outer(BD, theta)
    out, S = [], S0.copy()
    for _ in range(H):
        out.append(S)
        S = Acl @ S @ Acl.T + SIGMA ** 2 * np.outer(BD, BD) + W
    return out


def exact_return(theta, gamma=1.0):
    """Return J_gamma(theta) = E[sum_t gamma^t r_t]."""
    theta = np.asarray(theta, dtype=float)
    return -sum(gamma ** t * (np.trace(Q @ S) + RHO * (theta @ S @ theta + SIGMA ** 2))
                for t, S in enumerate(covariances(theta)))


def natural_gradient(theta, gamma=1.0, h=1e-6):
    """Return (grad J_gamma, G_gamma, G_gamma^-1 grad J_gamma) at theta."""
    theta = np.asarray(theta, dtype=float)
    grad = np.array([(exact_return(theta + h * u, gamma) - exact_return(theta - h * u, gamma))
                     / (2 * h) for u in np.eye(len(theta))])
    G = sum(gamma ** t * S / SIGMA ** 2 for t, S in enumerate(covariances(theta)))
    return grad, G, np.linalg.solve(G, grad)


def features(x):
    """Return the critic's state features phi(x): a constant and the quadratic terms."""
    p, v = x[..., 0], x[..., 1]
    return np.stack([np.ones_like(p), p * p, v * v, p * v], axis=-1)


N_PHI = 4


def sample(theta, n, rng):
    """Simulate n episodes at fixed theta; return arrays x (n, H+1, 2), u (n, H), r (n, H)."""
    theta = np.asarray(theta, dtype=float)
    x = np.zeros((n, H + 1, 2))
    u = np.zeros((n, H))
    x[:, 0] = rng.multivariate_normal(np.zeros(2), S0, size=n)
    for t in range(H):
        u[:, t] = x[:, t] @ theta + SIGMA * rng.standard_normal(n)
        x[:, t + 1] = x[:, t] @ AD.T + u[:, t, None] * BD + \
            rng.multivariate_normal(np.zeros(2), W, size=n)
    r = -(np.einsum('nti,ij,ntj->nt', x[:, :H], Q, x[:, :H]) + RHO * u ** 2)
    return x, u, r


def episodes(theta, n, rng):
    """Yield n Episode objects at fixed theta (scores from the policy in one pass)."""
    x, u, r = sample(theta, n, rng)
    for i in range(n):
        e, a = x[i, :H], u[i, :, None]
        yield Episode(POLICY.scores(theta, e, a), e, features(e), r[i], terminal=False)


def drive(agent, rng, n_episodes):
    """Run the agent on the plant for n episodes through observe(); the agent learns."""
    for _ in range(n_episodes):
        x = rng.multivariate_normal(np.zeros(2), S0)
        agent.begin_episode()
        a = POLICY.sample(agent.theta, x, rng)
        for t in range(H):
            r = -(x @ Q @ x + RHO * a[0] ** 2)
            x2 = AD @ x + BD * a[0] + rng.multivariate_normal(np.zeros(2), W)
            last = t == H - 1
            a2 = None if last else POLICY.sample(agent.theta, x2, rng)
            agent.observe(features(x), x, a, r, features(x2), x2, a2, done=False)
            x, a = x2, a2
        agent.end_episode()

"""A Hessian of the Lagrangian that keeps the contact laws' curvature positive semidefinite.

The smoothed contact laws (gait2dc.md §7.1–7.2) are nearly non-smooth: near the corner of the
normal law (F_y ≈ 0, y_c ≈ 0) and at the friction law's slip transition their curvature is of the
order of 1/√λ (λ_Y = 0.1, λ_X = 0.01) times a slip velocity that is a difference quotient over
h = T/N, positive or negative with the sign of the row's multiplier: along the solve, the friction
rows' share of the Lagrangian Hessian has eigenvalues down to −10⁶…−10⁷ in scaled variables.

Here each of those rows contributes only a positive semidefinite part of its exact curvature:
- normal law  c = F_y + 200 y_c − √(F_y² + 40000 y_c² + λ_Y): −√(·) is concave, so λ ∇²c is PSD
  exactly when λ ≤ 0; its contribution is min(λ, 0) ∇²c;
- friction    c = g(d₁) − g(d₂) − 2F_x, g(d) = √(d² + λ_X), d₁,₂ = μ F_y (10 v_x ∓ 1) − F_x, so
  ∇²c = g''(d₁) ∇d₁∇d₁ᵀ − g''(d₂) ∇d₂∇d₂ᵀ + (g'(d₁) − g'(d₂)) ∇²d with g'' > 0: each rank-one
  term is kept when λ times its coefficient is positive; the bilinear F_y·v_x term ∇²d is dropped.
- tendons    F_SEE = 0.01·δs + k·δs² (δs > 0) enters the moment rows and the contraction rows
  linearly, so their curvature in it is Σ_m λ_m^net · 2k_m [δs_m > 0] ∇δs_m ∇δs_mᵀ (δs is linear in θ
  and s) with λ^net = ∂(λᵀg)/∂F_SEE; the term is kept where λ^net > 0. Where a slack or inactive
  muscle's fibre length is nearly free, this term's negative part was what left IPOPT's KKT matrix
  of wrong inertia on most iterations (benchmarks/README.md).
Every other row and the objective keep their exact Hessian. The KKT conditions, and so the
optimum, are unchanged: only the Newton matrix differs, in rows where the exact one was indefinite.
Measured (benchmarks/README.md, medians over five slightly perturbed starts): the contact laws' split
took P01 from 265 to 240 iterations, at the same optimum from every start, and the running round trip
from 297 to 227; the tendons' took the iterations that need a second factorisation from about half to
a sixth of P01's, and the running round trip from 312 to 190 iterations, the feet-only one from 202 to 162.

solver.intervals builds the same matrix interval by interval, in well under a second instead of
some 12 s at N = 100, and is what IPOPT gets; this construction from the whole NLP remains for
``eliminate_velocities`` (whose q̇ couple three nodes) and as the tests' oracle.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from .model import muscles
from .model.contact import slip_arguments
from .model.functions import residual
from .model.layout import CONTACT0, NC, NM, NU, NX
from .model.parameters import Parameters, scaled_parameters


def contact_law_rows(problem) -> tuple[np.ndarray, list[np.ndarray]]:
    """NLP row indices of the normal-law rows (all contact points) and of each point's friction rows."""
    rows, N = problem.dynamics_rows, problem.nodes

    def at_nodes(model_row: int) -> np.ndarray:  # row `model_row` of f at nodes 1…N
        return np.arange(N) * len(rows) + int(np.flatnonzero(rows == model_row)[0])

    normal = np.concatenate([at_nodes(CONTACT0 + 4 * k + 1) for k in range(NC)])
    return normal, [at_nodes(CONTACT0 + 4 * k) for k in range(NC)]


def tendon_rank_one(x, xdot, u, params: Parameters, lam, rows: np.ndarray, g_scale: np.ndarray):
    """(δs, weights) of one node: adding Σ_m weight_m ∇δs_m ∇δs_mᵀ to the exact Hessian of λᵀg keeps
    only the positive part of its tendon curvature (module docstring). `x`, `xdot`, `u` are SX in
    physical units; `lam` holds the multipliers of the node's NLP rows `rows` (of the 66), which are
    f[rows] / g_scale."""
    F = ca.SX.sym("F_see", NM)
    g = residual(x, xdot, u, params, f_see=F)[rows.tolist()] / ca.DM(g_scale)
    theta, s = x[3:9], x[18:34]
    lam_net = ca.substitute(ca.jacobian(ca.dot(lam, g), F).T, F, muscles.see_force(s, theta, params))
    ds = muscles.tendon_elongation(s, theta, params)
    k = ca.DM([m.kSEE for m in params.muscles])
    return ds, -2 * k * ca.if_else(ds > 0, 1, 0) * ca.fmin(lam_net, 0)   # −min(λ_net, 0)·F_SEE''(δs)


def _tendon_terms(problem, lam_g: ca.MX) -> tuple[ca.MX, ca.MX]:
    """The tendons' rank-one terms at nodes 1…N of the whole NLP: (δs, weights), each 16N × 1."""
    rows, N = problem.dynamics_rows, problem.nodes
    x, xdot, u = ca.SX.sym("x", NX), ca.SX.sym("xdot", NX), ca.SX.sym("u", NU)
    lam = ca.SX.sym("lam", rows.size)
    subject = ca.SX.sym("subject", 2)
    params = problem.model.parameters if problem.subject is None else scaled_parameters(subject[0], subject[1])
    node = ca.Function("tendon_terms", [x, xdot, u, subject, lam],
                       list(tendon_rank_one(x, xdot, u, params, lam, rows, problem.g_scale[:rows.size])))
    S = problem.symbols
    subjects = ca.repmat(problem.subject if problem.subject is not None else ca.DM.zeros(2), 1, N)
    ds, weights = node.map(N, "serial")(S.X[:, 1:], S.Xdot, S.U[:, 1:], subjects,
                                        ca.reshape(lam_g[:rows.size * N], rows.size, N))
    return ca.reshape(ds, -1, 1), ca.reshape(weights, -1, 1)


def convexified_hessian(problem) -> ca.Function:
    """(x, p, lam_f, lam_g) → upper triangle of the modified Lagrangian Hessian (IPOPT's hess_lag)."""
    z, g = problem.z, problem.constraints
    params = problem.model.parameters
    lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", g.shape[0])
    normal, friction = contact_law_rows(problem)

    exact = np.ones(g.shape[0])           # rows whose exact curvature is kept
    exact[normal] = 0.0
    exact[np.concatenate(friction)] = 0.0
    is_normal = np.zeros(g.shape[0])
    is_normal[normal] = 1.0
    lam = lam_g * ca.DM(exact) + ca.fmin(lam_g, 0) * ca.DM(is_normal)
    hess = ca.hessian(lam_f * problem.objective + ca.dot(lam, g), z)[0]

    X, Xdot = problem.symbols.X[:, 1:], problem.symbols.Xdot
    for k, c in enumerate(params.contacts):
        Fx, Fy, vx = X[CONTACT0 + 4 * k + 2, :], X[CONTACT0 + 4 * k + 3, :], Xdot[CONTACT0 + 4 * k, :]
        lam_k = lam_g[friction[k].tolist()] / ca.DM(problem.g_scale[friction[k]])   # multiplier of the unscaled row
        for sign, d in zip((1, -1), slip_arguments(Fx, Fy, vx, c), strict=True):
            d = d.T
            weight = ca.fmax(sign * lam_k * params.lambda_x / (d**2 + params.lambda_x) ** 1.5, 0)  # λ·(±g''(d))
            J = ca.jacobian(d, z)
            hess = hess + ca.mtimes(J.T, ca.mtimes(ca.diag(weight), J))
    if problem.config.convexify_tendons:
        ds, weight = _tendon_terms(problem, lam_g)
        J = ca.jacobian(ds, z)
        hess = hess + ca.mtimes(J.T, ca.mtimes(ca.diag(weight), J))
    return ca.Function("hess_lag_convexified", [z, problem.p, lam_f, lam_g], [ca.triu(hess)],
                       ["x", "p", "lam_f", "lam_g"], ["hess_gamma_x_x"]).expand()

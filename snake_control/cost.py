"""
Manipulabilities, the cost ``V`` of the paper's eq. (12), and its analytic gradient ``eta``.

    V(q) = a' det(A^T A) + b' det(B B^T),   a' = a / l^(2 (q - 2)),   b' = b / l^(2 m)

with ``q = dim w = 3 + s`` and ``m`` wheeled links (docs/conventions.md, section 2; for the paper's
7-link robot ``a' = a / l^2``, ``b' = b / l^10``).  The normalized manipulabilities are

    manipulability_a = sqrt(det(A^T A)) / l^(q - 2),   manipulability_b = sqrt(det(B B^T)) / l^m.

``eta = dV/dtheta`` (active joints, ascending) comes from Jacobi's formula,
``d det(M) = tr(adj(M) dM)``, with the analytic derivatives of ``A`` and ``B``
(:func:`snake_control.kinematics.constraint_jacobian_derivatives`):

    d det(A^T A)/dx = 2 < A adj(A^T A), dA/dx >_F,   d det(B B^T)/dx = 2 < adj(B B^T) B, dB/dx >_F.

:func:`cost_gradient` contracts these with the structure of ``dJ/dphi_j`` in O(m n) (prefix sums
instead of the (n+2) x m x (n+2) tensor); :func:`cost_gradient_from_derivatives` is the plain
tensor contraction and :func:`cost_gradient_finite_difference` the central-difference reference,
both kept for tests and benchmarks.  The adjugate is formed from the eigen-decomposition of the
symmetric Gram matrix near the singular set, so the gradient stays exact where ``A^T A`` is not
invertible.

Example::

    >>> import numpy as np
    >>> from snake_control.robot import RobotDescription
    >>> robot = RobotDescription(links=7, half_link_length=0.0335, wheeled_links=(2, 4, 5, 6, 7))
    >>> straight = np.zeros(9)
    >>> round(manipulabilities(robot, straight).manipulability_a, 12)   # singular: det(A^T A) = 0
    0.0
    >>> q = np.array([0, 0, np.pi, 0.3, -0.2, 0.4, 0.1, -0.3, 0.2])
    >>> eta = cost_gradient(robot, q, a=5.0, b=1.0)
    >>> reference = cost_gradient_finite_difference(robot, q, a=5.0, b=1.0)
    >>> bool(np.linalg.norm(eta - reference) < 1e-6 * np.linalg.norm(reference))
    True
"""
from dataclasses import dataclass

import numpy as np
from snake_control.kinematics import (
    constraint_jacobian_derivatives,
    constraint_matrices,
    evaluate_constraints,
    index_structure,
    state_indices,
)


@dataclass(frozen=True)
class Manipulabilities:
    """``det(A^T A)``, ``det(B B^T)`` and the normalized (dimensionless) manipulabilities."""

    det_ata: float
    det_bbt: float
    manipulability_a: float
    manipulability_b: float


def cost_weights(robot, a, b):
    """
    Return ``(a', b')`` normalizing the cost's two terms by the link length.

    Module docstring.
    """
    length = robot.half_link_length
    return (a / length ** (2 * (robot.controlled_dim - 2)),
            b / length ** (2 * robot.wheeled_count))


def _gram_adjugate(gram):
    """
    ``(det, adj)`` of a symmetric positive semi-definite matrix, stable when it is singular.

    Well-conditioned: ``adj = det * inv``.  Near-singular (``det`` below ``1e-10`` of the scale
    ``(trace / size)^size``): from ``gram = U diag(lambda) U^T``,
    ``adj = U diag(prod_{j != i} lambda_j) U^T``, which stays exact where the inverse does not.
    """
    size = gram.shape[0]
    determinant = float(np.linalg.det(gram))
    scale = (np.trace(gram) / size) ** size
    if determinant > 1e-10 * scale:
        return determinant, determinant * np.linalg.inv(gram)
    eigenvalues, eigenvectors = np.linalg.eigh(gram)
    eigenvalues = np.maximum(eigenvalues, 0.0)   # round-off can make a zero eigenvalue negative
    products_without = np.prod(np.where(np.eye(size, dtype=bool), 1.0, eigenvalues[None, :]),
                               axis=1)
    return float(np.prod(eigenvalues)), (eigenvectors * products_without) @ eigenvectors.T


def manipulabilities_from_determinants(robot, det_ata, det_bbt):
    """:class:`Manipulabilities` from ``det(A^T A)`` and ``det(B B^T)``."""
    length = robot.half_link_length
    return Manipulabilities(
        det_ata, det_bbt,
        float(np.sqrt(max(det_ata, 0.0)) / length ** (robot.controlled_dim - 2)),
        float(np.sqrt(max(det_bbt, 0.0)) / length ** robot.wheeled_count))


def manipulabilities(robot, q, matrices=None):
    """:class:`Manipulabilities` of configuration ``q`` (``matrices``: precomputed ``(A, B)``)."""
    A, B = constraint_matrices(robot, q) if matrices is None else matrices
    return manipulabilities_from_determinants(robot, float(np.linalg.det(A.T @ A)),
                                              float(np.linalg.det(B @ B.T)))


def cost_value(robot, q, a, b, matrices=None):
    """``V(q) = a' det(A^T A) + b' det(B B^T)``."""
    measures = manipulabilities(robot, q, matrices)
    weight_a, weight_b = cost_weights(robot, a, b)
    return weight_a * measures.det_ata + weight_b * measures.det_bbt


def cost_gradient_and_measures(robot, q, a, b, evaluation=None):
    """
    ``(eta, Manipulabilities, V)`` at ``q``; ``eta = dV/dtheta`` over the active joints.

    ``evaluation``: the :class:`~snake_control.kinematics.ConstraintEvaluation` at ``q`` if the
    caller already has it.
    """
    if evaluation is None:
        evaluation = evaluate_constraints(robot, q)
    A, B = constraint_matrices(robot, q, evaluation.jacobian)
    terms = gradient_terms(robot, evaluation, A, B, a, b)
    measures = manipulabilities_from_determinants(robot, terms.det_ata, terms.det_bbt)
    return terms.eta, measures, terms.cost


@dataclass(frozen=True)
class GradientTerms:
    """What :func:`gradient_terms` computes; ``adj_bbt / det_bbt`` is ``(B B^T)^-1``."""

    eta: np.ndarray
    det_ata: float
    det_bbt: float
    adj_bbt: np.ndarray
    cost: float


def gradient_terms(robot, evaluation, A, B, a, b):
    """
    ``eta``, the Gram determinants, ``adj(B B^T)`` and ``V`` from ``J``'s evaluation and ``A, B``.

    The contraction ``eta_j = < G, dJ/dphi_j >_F`` is evaluated in closed form: for joint ``j``
    (1-based) only the links behind it turn, so with
    ``T_i = -G_ix cos theta_i - G_iy sin theta_i``, ``H = cumsum_columns(G_angles)`` and
    ``S_ik = -2 l sin(theta_i - theta_k) H_ik`` (``k < i``):

        eta_j = sum_{i > j} T_i + sum_{i > j} sum_{k <= j} S_ik      (links i, k 1-based).
    """
    weight_a, weight_b = cost_weights(robot, a, b)
    det_ata, adj_ata = _gram_adjugate(A.T @ A)
    det_bbt, adj_bbt = _gram_adjugate(B @ B.T)
    structure = index_structure(robot)
    # G with dV = < G, dJ >_F.  A = -J_w, so dA = -dJ_w: the w columns carry a minus sign.
    sensitivity = np.empty(evaluation.jacobian.shape)
    sensitivity[:, structure.w_index] = (-2.0 * weight_a) * (A @ adj_ata)
    sensitivity[:, structure.theta_index] = (2.0 * weight_b) * (adj_bbt @ B)
    # J[:, 0] = -sin(theta_i), J[:, 1] = cos(theta_i): reuse them instead of new trigonometry.
    translation_terms = (sensitivity[:, 1] * evaluation.jacobian[:, 0]
                         - sensitivity[:, 0] * evaluation.jacobian[:, 1])
    rotation_terms = np.cumsum(sensitivity[:, 2:], axis=1)
    rotation_terms *= evaluation.sin_differences
    prefix = np.cumsum(rotation_terms, axis=1)[:, :-1]           # sum over k <= j, j = 1..n-1
    behind = structure.behind_joint                               # [link i > joint j]
    per_joint = translation_terms @ behind
    per_joint -= (2.0 * robot.half_link_length) * np.einsum('ij,ij->j', prefix, behind)
    return GradientTerms(per_joint[structure.theta_joint_columns], det_ata, det_bbt, adj_bbt,
                         weight_a * det_ata + weight_b * det_bbt)


def cost_gradient(robot, q, a, b):
    """
    ``eta = dV/dtheta`` (active joints ascending), analytic.

    See :func:`cost_gradient_and_measures`.
    """
    return cost_gradient_and_measures(robot, q, a, b)[0]


def cost_gradient_from_derivatives(robot, q, a, b):
    """
    ``eta`` by contracting ``dV/dJ`` with the full analytic tensor ``dJ/dq`` (reference, O(m n^2)).

    ``dV = a' tr(adj(A^T A) d(A^T A)) + b' tr(adj(B B^T) d(B B^T))``.
    """
    A, B = constraint_matrices(robot, q)
    weight_a, weight_b = cost_weights(robot, a, b)
    adj_ata = _gram_adjugate(A.T @ A)[1]
    adj_bbt = _gram_adjugate(B @ B.T)[1]
    derivatives = constraint_jacobian_derivatives(robot, q)
    w_index, theta_index = state_indices(robot)
    gradient = np.empty(theta_index.size)
    for position, index in enumerate(theta_index):
        dA = -derivatives[index][:, w_index]
        dB = derivatives[index][:, theta_index]
        gradient[position] = (weight_a * np.trace(adj_ata @ (dA.T @ A + A.T @ dA))
                              + weight_b * np.trace(adj_bbt @ (dB @ B.T + B @ dB.T)))
    return gradient


def cost_gradient_finite_difference(robot, q, a, b, step=1e-4):
    """
    ``eta`` by central finite differences of :func:`cost_value` (reference for tests, benchmarks).

    ``step`` is in radians (accuracy against the analytic gradient, measured: docs/control.md).
    """
    q = np.asarray(q, dtype=float)
    _, theta_index = state_indices(robot)
    gradient = np.empty(theta_index.size)
    for position, index in enumerate(theta_index):
        forward, backward = q.copy(), q.copy()
        forward[index] += step
        backward[index] -= step
        gradient[position] = (cost_value(robot, forward, a, b)
                              - cost_value(robot, backward, a, b)) / (2.0 * step)
    return gradient

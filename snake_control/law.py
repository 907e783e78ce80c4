"""
The redundancy control law, eq. (8) of the paper.

    u = B+ A (w_d' - K (w - w_d)) + (I - B+ B) alpha eta,    B+ = B^T (B B^T)^-1,  eta = dV/dtheta

- ``u``: active joint velocities [rad/s], active joints ascending (``robot.active_joints``);
- ``w = [x_h, y_h, theta_h, phi_p ...]``; the error ``w - w_d`` has its angle components
  (``theta_h`` and the passive joint angles) wrapped to ``(-pi, pi]``;
- ``K``: positive diagonal gains (one per component of ``w``), ``alpha >= 0``; ``a, b > 0`` weigh
  the cost ``V`` (:mod:`snake_control.cost`).

The first (main) term makes ``B u = A (w_d' - K e)``; with ``A`` of full column rank the plant
``A w' = B u`` then gives ``e' = -K e`` (the paper's eq. (11) prints the sign of ``K`` wrongly,
docs/conventions.md, section 2).  The second term lies in the null space of ``B`` and so does not
disturb ``w``; it climbs ``V`` (``V' = ... + alpha eta^T (I - B+ B) eta >= 0``).

Example (the paper's case 2 at its initial state)::

    >>> import numpy as np
    >>> from snake_control.robot import RobotDescription
    >>> from snake_control.kinematics import constraint_matrices
    >>> robot = RobotDescription(links=7, half_link_length=0.0335, wheeled_links=(2, 4, 5, 6, 7))
    >>> q = np.r_[-0.01, -0.01, np.pi - 0.05, np.pi / np.array([90, 120, 110, 100, 80, 70])]
    >>> gains = ControlGains(K=[3, 3, 3], alpha=0.005, a=5, b=1)
    >>> result = control_input(robot, q, [0, 0, np.pi], [0.02, 0, 0], gains)
    >>> A, B = constraint_matrices(robot, q)
    >>> bool(np.allclose(B @ result.null_space_term, 0, atol=1e-12))
    True
    >>> bool(np.allclose(B @ result.u, A @ ([0.02, 0, 0] - 3 * result.error)))
    True
"""
from dataclasses import dataclass
import math

import numpy as np
from snake_control.cost import gradient_terms, manipulabilities_from_determinants
from snake_control.errors import DimensionError, GainError
from snake_control.kinematics import constraint_matrices, evaluate_constraints, state_indices


def wrap_angle(angle):
    """
    Wrap radians to ``(-pi, pi]`` (element-wise).

    The rounding of ``angle - 2 pi k`` can land a hair outside, e.g. at ``-11 pi`` (as a float):
    a result above ``pi`` (at or below ``-pi``) takes one more turn off (on).

    >>> (float(wrap_angle(-11 * np.pi)) <= np.pi, float(wrap_angle(3 * np.pi)),
    ...  float(wrap_angle(-np.pi)))
    (True, 3.141592653589793, 3.141592653589793)
    """
    angle = np.asarray(angle, dtype=float)
    wrapped = angle - 2.0 * np.pi * np.ceil((angle - np.pi) / (2.0 * np.pi))
    # Arithmetic, not np.where: a scalar stays a numpy scalar, as before the correction.
    wrapped = wrapped - 2.0 * np.pi * (wrapped > np.pi)
    return wrapped + 2.0 * np.pi * (wrapped <= -np.pi)


@dataclass(frozen=True)
class ControlGains:
    """
    Gains of law (8).

    ``K`` (positive, one per component of ``w``), ``alpha >= 0``, ``a, b > 0``.
    """

    K: tuple
    alpha: float = 0.0
    a: float = 5.0
    b: float = 1.0

    def __post_init__(self):
        gains = np.atleast_1d(np.asarray(self.K, dtype=float))
        if gains.ndim != 1 or gains.size == 0:
            raise GainError(f'K must be a list of positive gains (one per component of w), got '
                            f'{self.K!r}')
        for index, gain in enumerate(gains):
            if not math.isfinite(gain) or gain <= 0:
                raise GainError(f'K[{index}] must be a finite gain > 0 [1/s], got {gain!r}')
        object.__setattr__(self, 'K', tuple(float(g) for g in gains))
        for name, value, minimum_ok in (('alpha', self.alpha, 0.0), ('a', self.a, None),
                                        ('b', self.b, None)):
            if isinstance(value, bool) or not isinstance(value, (int, float)) \
                    or not math.isfinite(value):
                raise GainError(f'{name} must be a finite number, got {value!r}')
            if minimum_ok is not None and value < minimum_ok:
                raise GainError(f'{name} must be >= 0, got {value!r}')
            if minimum_ok is None and value <= 0:
                raise GainError(f'{name} must be > 0, got {value!r}')
            object.__setattr__(self, name, float(value))

    def gain_vector(self, robot):
        """``K`` as a vector of length ``3 + s``; a single value applies to every component."""
        if len(self.K) == 1:
            return np.full(robot.controlled_dim, self.K[0])
        if len(self.K) != robot.controlled_dim:
            raise GainError(f'K has {len(self.K)} gains but w of {robot.name} has '
                            f'{robot.controlled_dim} components')
        return np.asarray(self.K)


@dataclass(frozen=True)
class ControlResult:
    """
    ``u`` and its parts, with the diagnostics a user plots.

    ``error = w - w_d`` (angles wrapped), ``eta = dV/dtheta``; ``cost`` is ``V``.
    """

    u: np.ndarray
    main_term: np.ndarray
    null_space_term: np.ndarray
    error: np.ndarray
    eta: np.ndarray
    manipulability_a: float
    manipulability_b: float
    det_ata: float
    det_bbt: float
    cost: float


def tracking_error(robot, w, w_desired):
    """``w - w_d`` with the angle components (index >= 2) wrapped to ``(-pi, pi]``."""
    error = np.asarray(w, dtype=float) - np.asarray(w_desired, dtype=float)
    error[2:] = wrap_angle(error[2:])
    return error


def control_input(robot, q, w_desired, w_desired_rate, gains):
    """
    Law (8) at configuration ``q`` for the desired ``w_d``, ``w_d'``.

    Returns :class:`ControlResult`.
    """
    q = np.asarray(q, dtype=float)
    w_desired = np.asarray(w_desired, dtype=float)
    w_desired_rate = np.asarray(w_desired_rate, dtype=float)
    if w_desired.shape != (robot.controlled_dim,) or w_desired_rate.shape != w_desired.shape:
        raise DimensionError(f"w_d and w_d' must have 3 + s = {robot.controlled_dim} entries, got "
                             f'{w_desired.shape} and {w_desired_rate.shape}')
    evaluation = evaluate_constraints(robot, q)
    A, B = constraint_matrices(robot, q, evaluation.jacobian)
    w_index, _ = state_indices(robot)
    error = tracking_error(robot, q[w_index], w_desired)
    reference_rate = w_desired_rate - gains.gain_vector(robot) * error
    terms = gradient_terms(robot, evaluation, A, B, gains.a, gains.b)
    # B+ v = B^T (B B^T)^-1 v, and (B B^T)^-1 = adj / det (B has full row rank under conditions
    # 1-4).
    gram_inverse = terms.adj_bbt / terms.det_bbt
    main_term = B.T @ (gram_inverse @ (A @ reference_rate))
    null_space_term = gains.alpha * (terms.eta - B.T @ (gram_inverse @ (B @ terms.eta)))
    measures = manipulabilities_from_determinants(robot, terms.det_ata, terms.det_bbt)
    return ControlResult(main_term + null_space_term, main_term, null_space_term, error, terms.eta,
                         measures.manipulability_a, measures.manipulability_b, terms.det_ata,
                         terms.det_bbt, float(terms.cost))

"""
Kinematics of the wheeled snake: body points, the no-side-slip constraint J(q) q' = 0, A and B.

Conventions (docs/conventions.md, section 1):

- ``q = [x_h, y_h, theta_h, phi_1, ..., phi_{n-1}]`` (length ``n + 2``), metres and radians;
  q index ``2 + j`` holds ``phi_j`` (joint ``j`` 1-based).
- Absolute link angles ``theta_1 = theta_h``, ``theta_{i+1} = theta_i + phi_i``.
- The body extends from the head point ``P_0 = (x_h, y_h)`` along ``+theta_h``:
  ``P_i = P_{i-1} + 2 l (cos theta_i, sin theta_i)``; the wheel of link ``i`` is at
  ``C_i = P_{i-1} + l (cos theta_i, sin theta_i)``.  Head-first motion is along
  ``-(cos theta_h, sin theta_h)``.
- No side slip of wheeled link ``i``: ``n_i . dC_i/dt = 0`` with
  ``n_i = (-sin theta_i, cos theta_i)``:

      -sin(theta_i) x_h' + cos(theta_i) y_h'
          + sum_{k<i} 2 l cos(theta_i - theta_k) theta_k' + l theta_i' = 0,

  and ``theta_k' = theta_h' + sum_{j<k} phi_j'``.  One row per wheeled link (ascending link
  number) gives ``J(q) q' = 0``, ``J`` of shape ``(m, n + 2)``.  For ``i = 1`` this is the paper's
  head-link equation ``x_h' sin theta_h - y_h' cos theta_h - l theta_h' = 0``.
- ``w = [x_h, y_h, theta_h, phi_p ...]`` (passive joints ascending) and ``theta = [phi_a ...]``
  (active joints ascending); ``A = -J_w``, ``B = J_theta`` so that ``A w' = B u``, ``u = theta'``.

Example (a 7-link robot lying straight along +x, head at the origin)::

    >>> import numpy as np
    >>> from snake_control.robot import RobotDescription
    >>> robot = RobotDescription(links=7, half_link_length=0.0335, wheeled_links=(2, 4, 5, 6, 7))
    >>> q = np.zeros(9)
    >>> body = forward_kinematics(robot, q)
    >>> body.joint_points[-1].round(3).tolist()        # tail end P_7 = 7 * 2 l along +x
    [0.469, 0.0]
    >>> A, B = constraint_matrices(robot, q)
    >>> A.shape, B.shape, int(np.linalg.matrix_rank(A))   # straight body: A loses column rank
    ((5, 3), (5, 6), 2)
"""
from dataclasses import dataclass
import functools

import numpy as np
from snake_control.errors import DimensionError


@dataclass(frozen=True)
class BodyPoints:
    """
    Forward kinematics in the floor frame ``world`` (metres).

    ``joint_points``: ``P_0 .. P_n`` (head point, the joints, tail end), shape ``(n + 1, 2)``;
    ``link_midpoints``: ``C_1 .. C_n``, shape ``(n, 2)``; ``wheel_points``: ``C_i`` of the wheeled
    links only, shape ``(m, 2)``; ``link_angles``: ``theta_1 .. theta_n`` [rad].
    """

    joint_points: np.ndarray
    link_midpoints: np.ndarray
    wheel_points: np.ndarray
    link_angles: np.ndarray


@dataclass(frozen=True)
class _Structure:
    """Index arrays that depend on the robot only (cached per description)."""

    wheel_rows: np.ndarray          # 0-based link index of each constraint row, (m,)
    before_wheel: np.ndarray        # (m, n): link k strictly before the row's link (k < i)
    before_wheel_float: np.ndarray  # the same as 0.0 / 1.0, for masking by multiplication
    at_wheel: np.ndarray            # (m, n): link k is the row's link
    behind_joint: np.ndarray        # (m, n-1): row's link lies behind joint j (i0 >= j), j=1..n-1
    w_index: np.ndarray             # q indices of w
    theta_index: np.ndarray         # q indices of theta (active joints)
    theta_joint_columns: np.ndarray  # active joint j -> column j-1 in per-joint arrays


@functools.lru_cache(maxsize=64)
def index_structure(robot):
    """Index arrays of ``robot`` used by the kinematics and :mod:`snake_control.cost` (cached)."""
    n = robot.links
    wheel_rows = np.array(sorted(i - 1 for i in robot.wheeled_links), dtype=int)
    links = np.arange(n)
    before_wheel = links[None, :] < wheel_rows[:, None]
    at_wheel = links[None, :] == wheel_rows[:, None]
    joints = np.arange(1, n)
    behind_joint = (wheel_rows[:, None] >= joints[None, :]).astype(float)
    w_index = np.array([0, 1, 2] + [2 + j for j in sorted(robot.passive_joints)], dtype=int)
    theta_index = np.array([2 + j for j in robot.active_joints], dtype=int)
    theta_joint_columns = np.array([j - 1 for j in robot.active_joints], dtype=int)
    before_wheel_float = before_wheel.astype(float)
    for array in (wheel_rows, before_wheel, before_wheel_float, at_wheel, behind_joint, w_index,
                  theta_index, theta_joint_columns):
        array.setflags(write=False)
    return _Structure(wheel_rows, before_wheel, before_wheel_float, at_wheel, behind_joint,
                      w_index, theta_index, theta_joint_columns)


def _as_configuration(robot, q):
    q = np.asarray(q, dtype=float)
    if q.shape != (robot.links + 2,):
        raise DimensionError(f'q must have n + 2 = {robot.links + 2} entries for {robot.name}, '
                             f'got shape {q.shape}')
    return q


def link_angles(robot, q):
    """Absolute link angles ``theta_1 .. theta_n`` [rad]: ``theta_h + sum_{j<i} phi_j``."""
    q = _as_configuration(robot, q)
    angles = np.empty(robot.links)
    angles[0] = q[2]
    np.cumsum(q[3:], out=angles[1:])
    angles[1:] += q[2]
    return angles


def forward_kinematics(robot, q):
    """
    Joint points, link midpoints and wheel points of configuration ``q``.

    See :class:`BodyPoints`.
    """
    q = _as_configuration(robot, q)
    angles = link_angles(robot, q)
    directions = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    step = 2.0 * robot.half_link_length * directions
    joint_points = np.empty((robot.links + 1, 2))
    joint_points[0] = q[:2]
    joint_points[1:] = q[:2] + np.cumsum(step, axis=0)
    midpoints = joint_points[:-1] + robot.half_link_length * directions
    wheels = midpoints[index_structure(robot).wheel_rows]
    return BodyPoints(joint_points, midpoints, wheels, angles)


def _reverse_cumsum(matrix):
    """
    ``out[:, c] = sum_{k >= c} matrix[:, k]``.

    Right-multiplication by the lower-triangular ones matrix that maps ``[theta_h', phi'] ->
    theta'`` (absolute link rates).
    """
    return np.cumsum(matrix[:, ::-1], axis=1)[:, ::-1]


@dataclass(frozen=True)
class ConstraintEvaluation:
    """
    ``J(q)`` with the trigonometry it was built from, reused by :mod:`snake_control.cost`.

    ``angles``: ``theta_1..theta_n``; ``wheel_angles``: those of the wheeled links (rows of ``J``);
    ``sin_differences[r, k] = sin(theta_{i_r} - theta_k)`` masked to ``k < i_r`` (else 0).
    """

    jacobian: np.ndarray
    angles: np.ndarray
    wheel_angles: np.ndarray
    sin_differences: np.ndarray


def evaluate_constraints(robot, q):
    """:class:`ConstraintEvaluation` at ``q`` (the one place ``J`` is computed)."""
    q = _as_configuration(robot, q)
    structure = index_structure(robot)
    angles = link_angles(robot, q)
    wheel_angles = angles[structure.wheel_rows]
    differences = wheel_angles[:, None] - angles[None, :]
    length = robot.half_link_length
    # Coefficient of the absolute link rate theta_k' in row i (module docstring).
    link_coefficients = (2.0 * length) * np.cos(differences) * structure.before_wheel_float
    link_coefficients += length * structure.at_wheel
    jacobian = np.empty((structure.wheel_rows.size, robot.links + 2))
    jacobian[:, 0] = -np.sin(wheel_angles)
    jacobian[:, 1] = np.cos(wheel_angles)
    jacobian[:, 2:] = _reverse_cumsum(link_coefficients)
    return ConstraintEvaluation(jacobian, angles, wheel_angles,
                                np.sin(differences) * structure.before_wheel_float)


def constraint_jacobian(robot, q):
    """
    ``J(q)``, shape ``(m, n + 2)``: the no-side-slip constraints ``J q' = 0``.

    Rows: wheeled links ascending; columns: the entries of ``q``.
    """
    return evaluate_constraints(robot, q).jacobian


def constraint_jacobian_derivatives(robot, q):
    """
    Analytic ``dJ/dq``: array of shape ``(n + 2, m, n + 2)``, entry ``[c]`` is ``dJ/dq_c``.

    ``J`` depends on the angles only, so ``[0]`` and ``[1]`` (``x_h``, ``y_h``) are zero.  With
    ``d_i = d theta_i / d q_c`` (1 for every link when ``q_c = theta_h``; ``[i > j]`` when
    ``q_c = phi_j``): ``dJ[i, x] = -cos(theta_i) d_i``, ``dJ[i, y] = -sin(theta_i) d_i`` and the
    link coefficients change by ``-2 l sin(theta_i - theta_k) (d_i - d_k)``.
    """
    q = _as_configuration(robot, q)
    structure = index_structure(robot)
    n, m = robot.links, structure.wheel_rows.size
    angles = link_angles(robot, q)
    wheel_angles = angles[structure.wheel_rows]
    sine_terms = np.where(structure.before_wheel,
                          -2.0 * robot.half_link_length
                          * np.sin(wheel_angles[:, None] - angles[None, :]), 0.0)
    derivatives = np.zeros((n + 2, m, n + 2))
    link_index = np.arange(n)
    for column in range(2, n + 2):
        # d theta_i / d q_column for every link i (0-based): theta_h moves all, phi_j the links
        # > j.
        joint = column - 2
        moved = np.ones(n) if joint == 0 else (link_index >= joint).astype(float)
        moved_wheel = moved[structure.wheel_rows]
        derivatives[column, :, 0] = -np.cos(wheel_angles) * moved_wheel
        derivatives[column, :, 1] = -np.sin(wheel_angles) * moved_wheel
        derivatives[column, :, 2:] = _reverse_cumsum(
            sine_terms * (moved_wheel[:, None] - moved[None, :]))
    return derivatives


def state_indices(robot):
    """``(w_index, theta_index)``: the q indices of ``w`` and of ``theta`` (read-only arrays)."""
    structure = index_structure(robot)
    return structure.w_index, structure.theta_index


def split_state(robot, q):
    """``(w, theta)`` of configuration ``q``."""
    q = _as_configuration(robot, q)
    w_index, theta_index = state_indices(robot)
    return q[w_index], q[theta_index]


def compose_state(robot, w, theta):
    """Inverse of :func:`split_state`: ``q`` from ``w`` (length 3 + s) and ``theta`` (length p)."""
    w = np.asarray(w, dtype=float)
    theta = np.asarray(theta, dtype=float)
    if w.shape != (robot.controlled_dim,):
        raise DimensionError(f'w must have 3 + s = {robot.controlled_dim} entries, got {w.shape}')
    if theta.shape != (robot.input_dim,):
        raise DimensionError(f'theta must have n - 1 - s = {robot.input_dim} entries, got '
                             f'{theta.shape}')
    w_index, theta_index = state_indices(robot)
    q = np.empty(robot.links + 2)
    q[w_index] = w
    q[theta_index] = theta
    return q


def constraint_matrices(robot, q, jacobian=None):
    """
    Return ``(A, B)`` with ``A = -J_w`` (``m x (3 + s)``) and ``B = J_theta`` (``m x p``).

    ``A w' = B u``.
    """
    if jacobian is None:
        jacobian = constraint_jacobian(robot, q)
    w_index, theta_index = state_indices(robot)
    return -jacobian[:, w_index], jacobian[:, theta_index]


def _lstsq_gufunc():
    """
    LAPACK ``gelsd`` as :func:`numpy.linalg.lstsq` calls it, without its wrapper, or ``None``.

    ``numpy.linalg.lstsq`` spends more time checking and converting its arguments than solving a
    5 x 3 system (measured: 8.5 us a call against 4.3 us for its gufunc).  The gufunc is
    numpy's private ``_umath_linalg.lstsq``; it is used only if it exists and gives bitwise
    what ``lstsq`` gives on a test system, else :func:`_PlantSolver` falls back to ``lstsq``.
    """
    try:
        from numpy.linalg import _umath_linalg
        gufunc = _umath_linalg.lstsq
        a = np.array([[1.0, 2.0], [3.0, 4.5], [-1.0, 0.25]])
        b = np.array([1.0, -2.0, 0.5])
        rcond = np.finfo(float).eps * 3
        with np.errstate(all='ignore'):
            x = gufunc(a, b[:, None], rcond, signature='ddd->ddid')[0][:, 0]
        if np.array_equal(x, np.linalg.lstsq(a, b, rcond=None)[0]):
            return gufunc
    except Exception:     # noqa: B902 (any change of numpy's internals: use the public call)
        pass
    return None


_GELSD = _lstsq_gufunc()


class _PlantSolver:
    """
    :func:`plant_w_rate` of one robot, with everything that depends on the robot precomputed.

    The same operations as :func:`constraint_matrices` (``J`` as :func:`evaluate_constraints`
    builds it) then :func:`numpy.linalg.lstsq` (LAPACK ``gelsd``, SVD based, minimum-norm
    when ``A`` loses rank as on the singular sets), in the same order on the same values, so
    that the result is bitwise today's; what is saved is the per-call overhead: the robot's
    index arrays looked up (hashing the description), ``q`` checked, ``J``'s unused columns and
    its ``ConstraintEvaluation`` built, and ``lstsq``'s argument handling (measured: 32 us
    -> 22 us, quiet machine).  With ``A`` the ``m x (3 + s)`` matrix ``-J_w``:

    - ``theta_i = theta_h + sum_{j<i} phi_j``; ``c_ik = 2 l cos(theta_i - theta_k) [k < i]
      + l [k = i]`` for the wheeled links ``i`` (rows);
    - ``J[:, 2:]`` = the reverse cumulative sum of ``c`` along ``k`` (:func:`_reverse_cumsum`);
      ``J[:, 0] = -sin theta_i``, ``J[:, 1] = cos theta_i``;
    - ``w' = argmin |A w' - B u|`` (minimum norm), ``B u = J_theta u``.
    """

    def __init__(self, robot):
        structure = index_structure(robot)
        length = robot.half_link_length
        self.links = robot.links
        self.wheel_rows = structure.wheel_rows
        self.mask = structure.before_wheel_float
        self.two_length = 2.0 * length
        self.at_wheel = length * structure.at_wheel
        # columns of J[:, 2:] of the angular part of w, and of theta
        self.w_angle_columns = structure.w_index[2:] - 2
        self.theta_columns = structure.theta_index - 2
        self.shape = (structure.wheel_rows.size, structure.w_index.size)
        self.rcond = np.finfo(float).eps * max(self.shape)

    def __call__(self, q, u, perturb=None):
        angles = np.empty(self.links)
        angles[0] = q[2]
        np.cumsum(q[3:], out=angles[1:])
        angles[1:] += q[2]
        wheel_angles = angles[self.wheel_rows]
        coefficients = np.cos(wheel_angles[:, None] - angles[None, :])
        coefficients *= self.two_length
        coefficients *= self.mask
        coefficients += self.at_wheel
        link_rates = _reverse_cumsum(coefficients)
        a = np.empty(self.shape)
        np.sin(wheel_angles, out=a[:, 0])
        np.cos(wheel_angles, out=a[:, 1])
        np.negative(a[:, 1], out=a[:, 1])
        np.negative(link_rates[:, self.w_angle_columns], out=a[:, 2:])
        target = link_rates[:, self.theta_columns] @ u
        if perturb is not None:
            target = perturb(target)
        if _GELSD is None:
            return np.linalg.lstsq(a, target, rcond=None)[0]
        with np.errstate(invalid='raise', over='ignore', divide='ignore', under='ignore'):
            try:
                solution = _GELSD(a, target[:, None], self.rcond, signature='ddd->ddid')[0]
            except FloatingPointError:
                # the SVD did not converge: lstsq raises its LinAlgError
                return np.linalg.lstsq(a, target, rcond=None)[0]
        return solution[:, 0]


@functools.lru_cache(maxsize=64)
def plant_solver(robot):
    """
    Return :func:`plant_w_rate` of ``robot`` as a function ``(q, u, perturb=None) -> w'`` (cached).

    For a caller that solves many times for one robot (the simulated plant, 1000 times a
    second): it skips the checks of ``q`` and the lookups by robot.  ``q`` must be a float array
    of ``n + 2`` entries, ``u`` of ``p``.  Bitwise the result of :func:`plant_w_rate`:

    >>> from snake_control.robot import RobotDescription
    >>> robot = RobotDescription(links=7, half_link_length=0.0335, wheeled_links=(2, 4, 5, 6, 7))
    >>> q = np.array([0.5, 1.0, 1.5, 0.1, -0.2, 0.3, 0.05, -0.1, 0.2])
    >>> u = np.array([0.1, -0.2, 0.05, 0.3, -0.1, 0.2])
    >>> w_rate = plant_solver(robot)(q, u)
    >>> A, B = constraint_matrices(robot, q)
    >>> bool(np.array_equal(w_rate, np.linalg.lstsq(A, B @ u, rcond=None)[0]))
    True
    """
    return _PlantSolver(robot)


def plant_w_rate(robot, q, u, perturb=None):
    """
    ``w'`` for active joint velocities ``u``: ``A w' = B u`` solved in the least-squares sense.

    Exact whenever ``B u`` lies in the range of ``A`` (as under the control law (8)); otherwise the
    motion that minimizes the sum of squared lateral wheel slip velocities.  ``perturb``, if given,
    maps the wheels' constraint velocities ``B u`` to perturbed ones before solving (a slip model).
    Computed by :func:`plant_solver` (bitwise ``lstsq(A, B u)`` of :func:`constraint_matrices`).
    """
    q = _as_configuration(robot, q)
    return plant_solver(robot)(q, np.asarray(u, dtype=float), perturb)


def plant_rate(robot, q, u):
    """
    ``q'`` of the ideal kinematic plant for active joint velocities ``u``.

    ``w'`` from :func:`plant_w_rate`, and ``theta' = u``.
    """
    w_rate = plant_w_rate(robot, q, u)
    rate = np.empty(robot.links + 2)
    w_index, theta_index = state_indices(robot)
    rate[w_index] = w_rate
    rate[theta_index] = u
    return rate

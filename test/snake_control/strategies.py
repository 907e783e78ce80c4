"""
Hypothesis strategies: valid robots.

The paper's conditions 1-4 and inequality (7)) and configurations away from their singular sets,
with references written from the paper's formulas (independent of :mod:`snake_control`.

Valid robots are *constructed*, not filtered: ``n`` links (5..14 so that at least one layout
exists), ``s`` passive joints among ``1 .. n - 2`` (joint ``n - 1`` cannot be passive: link ``n``
must be wheeled, condition 2, and condition 3 would make it wheelless), the tail wheeled, the head
and each link ``j + 1`` behind a passive joint ``j`` wheelless, and ``m`` wheeled links with
``3 + s <= m <= n - 2 - s`` (inequality (7), ``m < n - 1 - s``).  :func:`layout_violations`
re-checks a layout from the conditions as the paper states them; the property tests assert that
both it and :meth:`RobotDescription.validate` accept every generated robot.

Configurations: head pose anywhere (|x|, |y| <= 2 m, any heading), joint angles in
``[-JOINT_RANGE, JOINT_RANGE]``, kept only when the dimensionless Jacobian blocks (angle columns
divided by ``l``) have smallest singular values of at least ``SINGULAR_MARGIN``: for ``A`` (w)
and ``B`` (theta) alike.  That keeps ``det(A^T A)`` and ``det(B B^T)`` away from zero, so
``B+`` and the finite differences are well conditioned.
"""
import math

from hypothesis import assume
from hypothesis import strategies as st
import numpy as np
from snake_control.robot import RobotDescription

MIN_LINKS, MAX_LINKS = 5, 14
JOINT_RANGE = 1.2            # rad
SINGULAR_MARGIN = 0.05       # smallest singular value of l-normalized A and B


def layout_violations(links, wheeled, passive):
    """
    Return the paper's conditions that the layout breaks (empty list: redundancy controllable).

    Written from section IV without the project's code: 1 head wheelless, 2 tail wheeled,
    3 link j + 1 wheelless behind a shape-controllable (passive) joint j, 4 passive joints are the
    shape-controllable points (true by construction here), (7) 3 + s <= m < (n - 1) - s.
    """
    wheeled, passive = set(wheeled), set(passive)
    problems = []
    if 1 in wheeled:
        problems.append('condition 1')
    if links not in wheeled:
        problems.append('condition 2')
    if any(j + 1 in wheeled for j in passive):
        problems.append('condition 3')
    if not all(1 <= j <= links - 1 for j in passive) or not all(1 <= i <= links for i in wheeled):
        problems.append('indices')
    m, s = len(wheeled), len(passive)
    if not 3 + s <= m < (links - 1) - s:
        problems.append('inequality (7)')
    return problems


@st.composite
def valid_robots(draw, max_links=MAX_LINKS):
    links = draw(st.integers(MIN_LINKS, max_links))
    s = draw(st.integers(0, min(2, (links - 5) // 2)))
    passive = draw(st.lists(st.integers(1, links - 2), min_size=s, max_size=s, unique=True))
    wheelless = {1} | {j + 1 for j in passive}
    candidates = [i for i in range(2, links) if i not in wheelless]
    m = draw(st.integers(3 + s, links - 2 - s))
    others = draw(st.lists(st.sampled_from(candidates), min_size=m - 1, max_size=m - 1,
                           unique=True))
    half_length = draw(st.floats(0.01, 0.2))
    return RobotDescription(links=links, half_link_length=half_length,
                            wheeled_links=tuple(sorted(others + [links])),
                            passive_joints=tuple(sorted(passive)), name='hypothesis')


def wheel_centres(robot, q):
    """
    ``C_i`` of every link (``(n, 2)``), from the geometry of conventions section 1.

    The body runs from ``(x_h, y_h)`` along ``+theta_h``, links ``2 l`` long, the wheel at the
    midpoint. Works on complex ``q`` too (for complex-step derivatives).
    """
    length = robot.half_link_length
    x, y = q[0], q[1]
    angle = q[2]
    centres = []
    for link in range(1, robot.links + 1):
        if link > 1:
            angle = angle + q[2 + link - 1]
        centres.append((x + length * np.cos(angle), y + length * np.sin(angle)))
        x = x + 2 * length * np.cos(angle)
        y = y + 2 * length * np.sin(angle)
    return np.array(centres)


def link_angle(robot, q, link):
    return q[2] + sum(q[3:3 + link - 1])


def lateral_velocities(robot, q, q_rate):
    """
    ``n_i . dC_i/dt`` of each wheeled link (ascending) for the motion ``q_rate`` at ``q``.

    The wheel centre's velocity ``dC_i/dq q'`` by a complex step along ``q_rate`` (exact to
    round-off), projected on the wheel axis ``n_i = (-sin theta_i, cos theta_i)`` (the no-side-slip
    constraint says: zero).
    """
    q, q_rate = np.asarray(q, float), np.asarray(q_rate, float)
    step = 1e-30
    velocity = wheel_centres(robot, q + 1j * step * q_rate).imag / step
    out = []
    for link in sorted(robot.wheeled_links):
        theta = link_angle(robot, q, link)
        out.append(-math.sin(theta) * velocity[link - 1, 0]
                   + math.cos(theta) * velocity[link - 1, 1])
    return np.array(out)


def reference_jacobian(robot, q):
    """``J(q)`` column by column from :func:`lateral_velocities` along each unit ``q'``."""
    size = robot.links + 2
    return np.column_stack([lateral_velocities(robot, q, np.eye(size)[c]) for c in range(size)])


def reference_indices(robot):
    """Return the q indices of ``w`` (x, y, theta_h, passive joints ascending) and of ``theta``."""
    passive = sorted(robot.passive_joints)
    active = [j for j in range(1, robot.links) if j not in passive]
    return [0, 1, 2] + [2 + j for j in passive], [2 + j for j in active]


def normalized_blocks(robot, jacobian):
    """
    Return ``(A, B)`` of ``jacobian`` with the angle columns divided by ``l``.

    Dimensionless.
    """
    w_index, theta_index = reference_indices(robot)
    scaled = jacobian.copy()
    scaled[:, 2:] /= robot.half_link_length
    return -scaled[:, w_index], scaled[:, theta_index]


def smallest_singular_values(robot, q):
    A, B = normalized_blocks(robot, reference_jacobian(robot, q))
    return (float(np.linalg.svd(A, compute_uv=False)[-1]),
            float(np.linalg.svd(B, compute_uv=False)[-1]))


@st.composite
def robots_and_configurations(draw, max_links=MAX_LINKS):
    """
    Draw ``(robot, q)``: a valid robot and a configuration away from its singular sets.

    At least ``SINGULAR_MARGIN`` away (module docstring).
    """
    robot = draw(valid_robots(max_links))
    head = [draw(st.floats(-2.0, 2.0)), draw(st.floats(-2.0, 2.0)),
            draw(st.floats(-math.pi, math.pi))]
    joints = draw(st.lists(st.floats(-JOINT_RANGE, JOINT_RANGE), min_size=robot.links - 1,
                           max_size=robot.links - 1))
    q = np.array(head + joints)
    sigma_a, sigma_b = smallest_singular_values(robot, q)
    assume(sigma_a >= SINGULAR_MARGIN and sigma_b >= SINGULAR_MARGIN)
    return robot, q


def vectors(size, bound=1.0):
    return st.lists(st.floats(-bound, bound), min_size=size, max_size=size).map(np.array)

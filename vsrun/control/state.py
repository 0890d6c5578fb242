"""The per-step state every task, barrier and solver reads, computed once per control step by the
episode loop: q, the camera Jacobian J, the features with L̂ and L̂1 (eq. 29), image points and depths,
all obstacle × capsule distances with their normals (eqs. 20–21), and J_P (eq. 22) on demand, cached for
the step so that two readers of the same pair share one Jacobian."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from vsrun import jit
from vsrun.safety.distance import KinematicModel, PairDistances, pair_distances, segment_pair_distances

__all__ = ["Interaction", "StepState", "finite_difference", "finite_difference_numpy"]


def finite_difference_numpy(current: np.ndarray, previous: np.ndarray, dt: float, rate: np.ndarray) -> None:
    """:func:`finite_difference` in numpy (the reference of its kernel, and the VSRUN_JIT=0 path)."""
    np.subtract(current, previous, out=rate)
    rate /= dt
    previous[...] = current


# ``current`` may be read-only (World's view of the obstacle centres); writable arrays match it too
@jit.kernel("void(Array(float64, 2, 'C', readonly=True), float64[:, ::1], float64, float64[:, ::1])",
            reference=finite_difference_numpy)
def _finite_difference_same_shape(current, previous, dt, rate):
    for i in range(current.shape[0]):
        for j in range(current.shape[1]):
            rate[i, j] = (current[i, j] - previous[i, j]) / dt
            previous[i, j] = current[i, j]


def finite_difference(current: np.ndarray, previous: np.ndarray, dt: float, rate: np.ndarray) -> None:
    """``rate`` = (current − previous) / dt, then ``previous`` = current (``previous`` and ``rate`` of one
    shape, ``current`` anything of it)."""
    if np.shape(current) == previous.shape:  # what the kernel reads (it does not broadcast)
        _finite_difference_same_shape(current, previous, dt, rate)
    else:
        finite_difference_numpy(current, previous, dt, rate)


@dataclass(slots=True)
class Interaction:
    """The proximities of eq. (20) as one controller sees them, once per step (read by the planner, the
    controller and the log alike). Allocated once per episode with the step state, filled in place."""

    distances: np.ndarray  # (M,) effective distances ν sees: the measured ones, or `anticipated`
    nu1: np.ndarray  # (M,) repulsion activation per obstacle
    nu2: float  # task relaxation after the FOV guard
    repels: np.ndarray  # (M,) bool: obstacles whose repulsion (and J_P) the law computes
    nu1_max: float = 0.0  # largest ν1 (0 without obstacles)
    anticipated: np.ndarray | None = None  # (M,) buffer of the distances shortened by anticipation

    @classmethod
    def allocate(cls, n_obstacles: int) -> Interaction:
        M = n_obstacles
        return cls(distances=np.full(M, np.inf), nu1=np.zeros(M), nu2=0.0, repels=np.zeros(M, dtype=bool),
                   anticipated=np.full(M, np.inf))


@dataclass(slots=True)
class StepState:
    """One control step's inputs. Arrays are filled in place by :meth:`update_*`; readers never write."""

    robot: KinematicModel
    n_obstacles: int
    dt: float
    t: float = 0.0
    q: np.ndarray = field(default=None)  # (nq,)
    # (nq,) the position the joint servo tracks: the integral of the applied commands (a real velocity interface
    # reports it as the commanded position); q_ref − q is the servo's tracking error
    q_ref: np.ndarray = field(default=None)
    J: np.ndarray = field(default=None)  # (6, nq) camera twist Jacobian, camera frame
    ends: np.ndarray = field(default=None)  # (K, 2, 3) capsule end points, world
    xy: np.ndarray = field(default=None)  # (N, 2) normalised image points
    Z: np.ndarray = field(default=None)  # (N,) depths
    fov_margin_px: float = np.inf
    s: np.ndarray | None = None  # (n,) features (None when undefined this step)
    s1: np.ndarray | None = None  # (k,)
    L_hat: np.ndarray | None = None  # (n, 6) eq. (29)
    L1_hat: np.ndarray | None = None  # (k, 6)
    s_des: np.ndarray | None = None  # (n,) desired, with feed-forward (eq. 25)
    s_des_dot: np.ndarray | None = None
    s1_des: np.ndarray | None = None  # (k,)
    s1_des_dot: np.ndarray | None = None
    centers: np.ndarray = field(default=None)  # (M, 3) obstacle centres
    obstacle_velocity: np.ndarray = field(default=None)  # (M, 3)
    obstacle_radii: np.ndarray = field(default=None)  # (M,) m, of the spheres or the capsules' axes
    pairs: PairDistances = field(default=None)  # (M, K)
    # views of `pairs`' closest-capsule arrays:
    distances: np.ndarray = field(default=None)  # (M,) closest capsule per obstacle
    closest_capsule: np.ndarray = field(default=None)  # (M,) int
    D: np.ndarray = field(default=None)  # (M, 3) normal at the closest capsule
    obstacle_position_std: float = 0.0  # m, the sensed obstacle positions' standard deviation per axis
    obstacle_speed_std: float = 0.0  # m/s, the sensed velocities' standard deviation per axis
    obstacle_age_s: float = 0.0  # s, how old the newest obstacle reading is (0: the oracle's, of now)
    interaction: Interaction = field(default=None)  # filled by the controller's prepare()
    _J_P: np.ndarray = field(default=None)  # (M, K, 3, nq) cache, valid where _J_P_valid
    _J_P_valid: set[tuple[int, int]] = field(default_factory=set)  # the (m, k) cached this step
    _tracking: bool = False  # update_obstacles has seen the centres once (finite differences from there)
    # capsule obstacles (update_obstacle_segments): their axes, end velocities, and the closest axis points
    segments: np.ndarray = field(default=None)  # (M, 2, 3)
    segment_velocity: np.ndarray = field(default=None)  # (M, 2, 3)
    _axis_point: np.ndarray = field(default=None)  # (M, K, 3)
    _axis_param: np.ndarray = field(default=None)  # (M, K)

    def __post_init__(self) -> None:
        robot, M = self.robot, self.n_obstacles
        K, nq = len(robot.capsule_radii), robot.nq
        self.q, self.J, self.ends = np.zeros(nq), np.zeros((6, nq)), np.zeros((K, 2, 3))
        self.q_ref = np.zeros(nq)
        self.centers, self.obstacle_velocity = np.zeros((M, 3)), np.zeros((M, 3))
        self.obstacle_radii = np.zeros(M)
        self.pairs = PairDistances.allocate(M, K)
        self.distances, self.D = self.pairs.closest_surface, self.pairs.closest_normal
        self.closest_capsule = self.pairs.closest
        self.interaction = Interaction.allocate(M)
        self._J_P = np.zeros((M, K, 3, nq))
        self.segments, self.segment_velocity = np.zeros((M, 2, 3)), np.zeros((M, 2, 3))
        self._axis_point, self._axis_param = np.zeros((M, K, 3)), np.zeros((M, K))

    def update_kinematics(self, t: float, q: np.ndarray, q_ref: np.ndarray | None = None) -> None:
        """Forward kinematics at ``q``: J and the capsules; invalidates the J_P cache. ``q_ref``: the servo's
        reference (None: ``q``, no tracking error known)."""
        self.t = t
        self.q[:] = q
        self.q_ref[:] = q if q_ref is None else q_ref
        self.robot.update(q, self.J, self.ends)
        self._J_P_valid.clear()

    def update_obstacles(self, centers: np.ndarray, radii: np.ndarray, velocity: np.ndarray | None = None) -> None:
        """All obstacle × capsule distances (eqs. 20–21) and the closest capsule per obstacle.

        ``velocity`` None: the obstacles' velocity from the time variation of their measured positions (V̇_rep,
        section III.C), the finite difference over ``dt`` since the last call; zero at the first."""
        self._follow(centers, velocity, self.centers, self.obstacle_velocity)
        self.obstacle_radii[:] = radii
        pair_distances(self.ends, self.robot.capsule_radii, self.centers, radii, out=self.pairs)

    def _follow(self, now: np.ndarray, velocity: np.ndarray | None, positions: np.ndarray, rates: np.ndarray) -> None:
        """``positions`` = ``now``; ``rates`` = ``velocity``, or the finite difference since the last call (zero at
        the first)."""
        if velocity is not None:
            positions[:] = now
            rates[:] = velocity
        elif not self._tracking:
            positions[:] = now
            rates[:] = 0.0
            self._tracking = True
        else:
            finite_difference(now, positions, self.dt, rates)

    def update_obstacle_segments(self, segments: np.ndarray, radii: np.ndarray,
                                 velocity: np.ndarray | None = None) -> None:
        """:meth:`update_obstacles` for capsule obstacles: axes ``segments`` (M, 2, 3) (a sphere has both ends at its
        centre), end velocities ``velocity`` (M, 2, 3) or None for the finite difference since the last call.

        ``centers`` is then each obstacle's axis point closest to the robot (O of eq. 21) and
        ``obstacle_velocity`` the velocity of that point of the segment, (1 − u) v_a + u v_b."""
        self._follow(np.reshape(segments, (-1, 3)), None if velocity is None else np.reshape(velocity, (-1, 3)),
                     self.segments.reshape(-1, 3), self.segment_velocity.reshape(-1, 3))
        self.obstacle_radii[:] = radii
        segment_pair_distances(self.ends, self.robot.capsule_radii, self.segments, radii, self.pairs,
                               self._axis_point, self._axis_param)
        rows = np.arange(self.n_obstacles)
        u = self._axis_param[rows, self.closest_capsule][:, None]
        self.centers[:] = self._axis_point[rows, self.closest_capsule]
        np.multiply(1.0 - u, self.segment_velocity[:, 0], out=self.obstacle_velocity)
        self.obstacle_velocity += u * self.segment_velocity[:, 1]

    def pair_jacobian(self, m: int, k: int) -> np.ndarray:
        """(3, nq) J_P of eq. (22) at the closest point of capsule ``k`` to obstacle ``m`` (cached)."""
        J_P = self._J_P[m, k]
        if (m, k) not in self._J_P_valid:
            self.robot.point_jacobian(k, self.pairs.point[m, k], out=J_P)
            self._J_P_valid.add((m, k))
        return J_P

    def closest_jacobian(self, m: int) -> np.ndarray:
        """J_P of obstacle ``m``'s closest robot point (the control point of eqs. 21–22)."""
        return self.pair_jacobian(m, int(self.closest_capsule[m]))

    @property
    def features_valid(self) -> bool:
        return self.s is not None

"""Pose smoothing with gtsam iSAM2 over Pose3 keyframes in the map frame M.

Factors (specs/mapping.md section 4):

- a prior on the first keyframe;
- wheel odometry between consecutive keyframes (BetweenFactorPose3): in-plane
  sigmas grow with the distance driven; out-of-plane motion (z, roll, pitch)
  is tightly bounded because the robot rides on the wall; a Huber kernel lets
  a slip through without tearing the graph;
- ICP registrations between keyframes (BetweenFactorPose3 with the ICP
  information matrix, Huber), rejected when their fitness is low;
- the inclinometer: the measured gravity direction in the body frame against
  the wall's known gravity in M (a custom factor on the rotation);
- wall contact: the robot rides on the wall, so its z axis is the wall normal
  (within wall_tilt_sigma_rad) and its origin is on the wall plane (within
  wall_height_sigma_m). On a vertical wall this is what fixes the roll about the
  gravity direction, which an inclinometer cannot see;
- georeference fixes: the prism on the robot measured in the global CRS, taken
  to M through T_geo_map (a custom factor with the lever arm, Huber). A fix
  far from its prediction is rejected before it enters the graph, and counted.

Poses are 4x4 T_map_body; covariances are 6x6 on the tangent space (omega, rho)
for a right perturbation T Exp(xi), as gtsam's Pose3 marginals.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from travmap.frames import invert, rot_z, skew, so3_exp


@dataclass
class SmootherParams:
    """Noise models of the smoother's factors (SI units, radians)."""

    odometry_fraction: float = 0.02  # in-plane translation sigma per metre driven
    odometry_floor_m: float = 0.001
    odometry_yaw_rad_per_m: float = math.radians(1.0)
    odometry_yaw_floor_rad: float = math.radians(0.05)
    wall_plane_sigma_m: float = 0.002  # out-of-plane translation between keyframes
    wall_tilt_sigma_rad: float = math.radians(
        0.3
    )  # roll / pitch change between keyframes, and absolute
    wall_height_sigma_m: float = (
        0.003  # the body origin's height off the map plane (waviness, wheels)
    )
    prior_sigmas: tuple[float, ...] = (math.radians(0.5),) * 3 + (0.01,) * 3
    inclinometer_sigma_rad: float = math.radians(0.1)
    fix_sigma_m: float = 0.003
    fix_gate_sigma: float = 6.0
    huber_k: float = 1.345
    icp_min_fitness: float = 0.5
    prism_offset_m: tuple[float, float, float] = (0.0, 0.0, 0.6)
    window_keyframes: int = 300  # estimates read back / watched: the latest this many keyframes

    @classmethod
    def from_config(cls, config) -> SmootherParams:
        """The smoother of a config's ``localization`` (sensor noise), ``robot`` (the prism) and
        ``map`` (window) sections."""
        noise = config.localization
        return cls(
            odometry_fraction=max(
                noise.odometry_noise_fraction + noise.odometry_slip_fraction, 1e-3
            ),
            odometry_yaw_rad_per_m=max(math.radians(noise.odometry_heading_noise_deg_per_m), 1e-4),
            inclinometer_sigma_rad=max(math.radians(noise.inclinometer_noise_deg), 1e-4),
            fix_sigma_m=max(noise.fix_noise_m, 1e-4),
            prism_offset_m=tuple(config.robot.prism_offset_m),
            window_keyframes=config.map.smoother_window_keyframes,
        )


def inclinometer_update(
    T_map_body: np.ndarray,
    cov: np.ndarray,
    gravity_body: np.ndarray,
    gravity_map: np.ndarray,
    sigma_rad: float,
    rocking_sigma_rad: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """One inclinometer reading fused into a pose between keyframes (an extended Kalman update).

    The same measurement as the smoother's factor: the measured gravity direction in the body
    frame against R^T g_map, with isotropic noise ``sigma_rad``. ``rocking_sigma_rad`` is how
    far the chassis may have tilted on the wall since the pose's keyframe; it widens the prior
    of the tilts the reading observes (about the in-plane axes across gravity), and of those
    only, so the tilt about gravity keeps the keyframe's variance. The rotation alone is
    updated (the chassis rocks about its wheels, not about the keyframe's position).
    T_map_body 4x4; cov 6x6 on (omega, rho) for a right perturbation T Exp(xi), as
    :meth:`PoseSmoother.pose_at` returns it. Returns the updated pose and covariance (Joseph
    form, symmetric).
    """
    R = T_map_body[:3, :3]
    g_map = np.asarray(gravity_map, dtype=float)
    g_map = g_map / np.linalg.norm(g_map)
    measured = np.asarray(gravity_body, dtype=float)
    measured = measured / np.linalg.norm(measured)
    predicted = R.T @ g_map
    H = skew(predicted)  # d(Exp(-omega) R^T g)/d omega, in the body frame
    in_plane = np.diag([1.0, 1.0, 0.0])
    along = in_plane @ predicted  # gravity's part in the body's wall plane
    prior = cov[:3, :3] + rocking_sigma_rad**2 * (in_plane - np.outer(along, along))
    noise = np.eye(3) * sigma_rad**2
    K = np.linalg.solve(H @ prior @ H.T + noise, H @ prior).T
    T = T_map_body.copy()
    T[:3, :3] = R @ so3_exp(K @ (measured - predicted))
    A = np.eye(3) - K @ H
    updated = cov.copy()
    updated[:3, :3] = A @ prior @ A.T + K @ noise @ K.T
    updated[:3, :3] = 0.5 * (updated[:3, :3] + updated[:3, :3].T)
    updated[:3, 3:] = A @ cov[:3, 3:]
    updated[3:, :3] = updated[:3, 3:].T
    return T, updated


def planar_pose(x_m: float, y_m: float, yaw_rad: float) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = rot_z(yaw_rad)
    T[:3, 3] = (x_m, y_m, 0.0)
    return T


@dataclass
class Keyframe:
    key: int
    time_s: float
    odometry: np.ndarray  # the odometry pose (4x4) at this keyframe
    fused_pose: np.ndarray | None = None  # the pose its frames were last fused with


@dataclass
class SmootherStats:
    keyframes: int = 0
    fixes_used: int = 0
    fixes_rejected: int = 0
    icp_used: int = 0
    icp_rejected: int = 0
    inclinometer: int = 0
    rebases: int = 0  # rebuilds of the graph on its latest window


class PoseSmoother:
    """iSAM2 over keyframes; the current pose is the newest keyframe plus odometry since."""

    def __init__(self, params: SmootherParams, T_geo_map: np.ndarray, gravity_map: np.ndarray):
        import gtsam

        self._g = gtsam
        self.params = params
        self.T_map_geo = invert(np.asarray(T_geo_map, dtype=float))
        self.gravity_map = np.asarray(gravity_map, dtype=float) / np.linalg.norm(gravity_map)
        self._isam_params = gtsam.ISAM2Params()
        self._isam_params.setRelinearizeThreshold(0.01)
        self.isam = gtsam.ISAM2(self._isam_params)
        # Bounded graph: past 2 x window_keyframes, iSAM2 is rebuilt on the latest window with the
        # oldest kept keyframe's marginal as its prior (older keyframes keep their estimate).
        self._base = 0  # oldest keyframe in the graph
        self._factors: list[tuple[int, object]] = []  # (oldest keyframe it touches, factor)
        self._frozen_marginals: dict[int, np.ndarray] = {}  # of keyframes dropped from the graph
        self.keyframes: list[Keyframe] = []
        self.estimate: dict[int, np.ndarray] = {}
        self.stats = SmootherStats()
        self._huber = gtsam.noiseModel.mEstimator.Huber.Create(params.huber_k)
        self._graph = gtsam.NonlinearFactorGraph()
        self._values = gtsam.Values()
        self._held_fix: tuple[int, np.ndarray] | None = (
            None  # a fix held back as a possible outlier
        )
        self._marginal_cache: dict[int, np.ndarray] = {}  # marginals of the current estimate

    # --------------------------------------------------------------- helpers

    def _pose3(self, T: np.ndarray):
        return self._g.Pose3(self._g.Rot3(T[:3, :3]), self._g.Point3(*T[:3, 3]))

    @staticmethod
    def _matrix(pose) -> np.ndarray:
        return np.asarray(pose.matrix())

    def _robust(self, base):
        return self._g.noiseModel.Robust.Create(self._huber, base)

    def _key(self, index: int) -> int:
        return self._g.symbol_shorthand.X(index)

    def _add_factor(self, factor) -> None:
        """A factor for the next update, remembered for a rebuild of the graph."""
        self._graph.add(factor)
        oldest = min(self._g.Symbol(k).index() for k in factor.keys())
        self._factors.append((oldest, factor))

    def _rebase(self, new_base: int) -> None:
        """Rebuild iSAM2 on keyframes [new_base, n): their factors, their current estimates, and a
        Gaussian prior on new_base from its marginal (the information of what is dropped)."""
        g = self._g
        window = self.params.window_keyframes
        for i in range(max(self._base, new_base - window), new_base):
            self._frozen_marginals[i] = self.marginal(i)
        # Only the latest dropped ones can still be asked for (frames stored for a re-fusion).
        for i in [i for i in self._frozen_marginals if i < new_base - window]:
            del self._frozen_marginals[i]
        prior = g.PriorFactorPose3(
            self._key(new_base),
            self._pose3(self.estimate[new_base]),
            g.noiseModel.Gaussian.Covariance(self.marginal(new_base)),
        )
        self._factors = [(new_base, prior)] + [(i, f) for i, f in self._factors if i >= new_base]
        graph = g.NonlinearFactorGraph()
        for _, f in self._factors:
            graph.add(f)
        values = g.Values()
        for i in range(new_base, len(self.keyframes)):
            values.insert(self._key(i), self._pose3(self.estimate[i]))
        self.isam = g.ISAM2(self._isam_params)
        self.isam.update(graph, values)
        self._base = new_base
        self._marginal_cache = {}
        self.stats.rebases += 1

    # --------------------------------------------------------------- factors

    def add_keyframe(
        self, time_s: float, odometry_pose: np.ndarray, gravity_body: np.ndarray | None = None
    ) -> int:
        """A new keyframe at the odometry pose (4x4); returns its index. The first one anchors the graph."""
        g = self._g
        index = len(self.keyframes)
        key = self._key(index)
        if index == 0:
            initial = odometry_pose
            self._add_factor(
                g.PriorFactorPose3(
                    key,
                    self._pose3(initial),
                    g.noiseModel.Diagonal.Sigmas(np.asarray(self.params.prior_sigmas)),
                )
            )
        else:
            prev = self.keyframes[-1]
            delta = invert(prev.odometry) @ odometry_pose
            dist = float(np.hypot(*delta[:2, 3]))
            p = self.params
            s_xy = p.odometry_floor_m + p.odometry_fraction * dist
            s_yaw = p.odometry_yaw_floor_rad + p.odometry_yaw_rad_per_m * dist
            sigmas = np.array(
                [
                    p.wall_tilt_sigma_rad,
                    p.wall_tilt_sigma_rad,
                    s_yaw,
                    s_xy,
                    s_xy,
                    p.wall_plane_sigma_m,
                ]
            )
            self._add_factor(
                g.BetweenFactorPose3(
                    self._key(index - 1),
                    key,
                    self._pose3(delta),
                    self._robust(g.noiseModel.Diagonal.Sigmas(sigmas)),
                )
            )
            initial = self.estimate[index - 1] @ delta
        self._values.insert(key, self._pose3(initial))
        self.estimate[index] = initial
        self.keyframes.append(Keyframe(index, time_s, np.array(odometry_pose, dtype=float)))
        self.stats.keyframes += 1
        self._add_wall_contact(key)
        if gravity_body is not None:
            self._add_inclinometer(key, np.asarray(gravity_body, dtype=float))
        return index

    def _add_wall_contact(self, key: int) -> None:
        g = self._g
        e_z = np.array([0.0, 0.0, 1.0])

        def error(this, values, H):
            pose = values.atPose3(this.keys()[0])
            R = pose.rotation().matrix()
            if H is not None:
                # d(R Exp(omega) e_z) = -R [e_z]x omega;  d t_z / d rho = R[2, :]
                J = np.zeros((4, 6))
                J[:3, :3] = -R @ skew(e_z)
                J[3, 3:] = R[2, :]
                H[0] = J
            return np.concatenate([R @ e_z - e_z, [pose.translation()[2]]])

        p = self.params
        noise = g.noiseModel.Diagonal.Sigmas(
            np.array([p.wall_tilt_sigma_rad] * 3 + [p.wall_height_sigma_m])
        )
        self._add_factor(g.CustomFactor(noise, [key], error))

    def _add_inclinometer(self, key: int, gravity_body: np.ndarray) -> None:
        g = self._g
        g_map = self.gravity_map
        measured = gravity_body / np.linalg.norm(gravity_body)

        def error(this, values, H):
            R = values.atPose3(this.keys()[0]).rotation().matrix()
            predicted = R.T @ g_map
            if H is not None:
                # d/d omega of (R Exp(omega))^T g = Exp(-omega) R^T g  ->  [R^T g]x
                H[0] = np.hstack([skew(predicted), np.zeros((3, 3))])
            return predicted - measured

        noise = g.noiseModel.Isotropic.Sigma(3, self.params.inclinometer_sigma_rad)
        self._add_factor(g.CustomFactor(noise, [key], error))
        self.stats.inclinometer += 1

    def add_fix(self, position_geo_m: np.ndarray) -> bool:
        """A prism fix (global CRS) on the newest keyframe; False when gated out as an outlier.

        A fix far from its prediction is held back. If the next fix is also far
        from its prediction but consistent with the held one (their difference
        matches the odometry between them), the odometry is what is wrong (a
        slip): both enter the graph, and the robust odometry factor gives way.
        An isolated wild fix never enters it.
        """
        if not self.keyframes:
            return False
        index = len(self.keyframes) - 1
        measured = (
            self.T_map_geo[:3, :3] @ np.asarray(position_geo_m, dtype=float) + self.T_map_geo[:3, 3]
        )
        lever = np.asarray(self.params.prism_offset_m, dtype=float)
        T = self.estimate[index]
        predicted = T[:3, :3] @ lever + T[:3, 3]
        cov = self.marginal_or_none(index)
        spread = self.params.fix_sigma_m**2
        if cov is not None:
            J = np.hstack([-T[:3, :3] @ skew(lever), T[:3, :3]])
            spread += float(np.max(np.linalg.eigvalsh(J @ cov @ J.T)))
        if (
            np.linalg.norm(measured - predicted)
            <= self.params.fix_gate_sigma * math.sqrt(spread) + 0.01
        ):
            self._add_fix_factor(index, measured, lever)
            self._held_fix = None
            return True
        held = self._held_fix
        if held is not None:
            held_index, held_measured = held
            # Where the held fix's prism would be now, by the odometry between the two keyframes.
            motion = invert(self.keyframes[held_index].odometry) @ self.keyframes[index].odometry
            T_held = self.estimate[held_index]
            expected_now = (T_held @ motion)[:3, :3] @ lever + (T_held @ motion)[:3, 3]
            expected_then = T_held[:3, :3] @ lever + T_held[:3, 3]
            implied = measured - held_measured
            if (
                np.linalg.norm(implied - (expected_now - expected_then))
                <= 4.0 * self.params.fix_sigma_m + 0.005
            ):
                self._add_fix_factor(held_index, held_measured, lever)
                self._add_fix_factor(index, measured, lever)
                self.stats.fixes_rejected -= 1  # the held one was not an outlier after all
                self._held_fix = None
                return True
        self._held_fix = (index, measured)
        self.stats.fixes_rejected += 1
        return False

    def _add_fix_factor(self, index: int, measured: np.ndarray, lever: np.ndarray) -> None:
        g = self._g

        def error(this, values, H):
            pose = values.atPose3(this.keys()[0])
            R = pose.rotation().matrix()
            if H is not None:
                H[0] = np.hstack([-R @ skew(lever), R])
            return R @ lever + pose.translation() - measured

        noise = self._robust(g.noiseModel.Isotropic.Sigma(3, self.params.fix_sigma_m))
        self._add_factor(g.CustomFactor(noise, [self._key(index)], error))
        self.stats.fixes_used += 1

    def add_registration(
        self, index_a: int, index_b: int, T_a_b: np.ndarray, information: np.ndarray, fitness: float
    ) -> bool:
        """An ICP result between keyframes a and b (T_a_b: b in a's frame); False when rejected."""
        g = self._g
        if fitness < self.params.icp_min_fitness or not np.all(np.isfinite(information)):
            self.stats.icp_rejected += 1
            return False
        info = 0.5 * (information + information.T) + np.eye(6) * 1e-3  # keep it positive definite
        noise = self._robust(g.noiseModel.Gaussian.Information(info))
        self._add_factor(
            g.BetweenFactorPose3(self._key(index_a), self._key(index_b), self._pose3(T_a_b), noise)
        )
        self.stats.icp_used += 1
        return True

    def update(self, max_extra_iterations: int = 4, tolerance_m: float = 1e-4) -> None:
        """Run an iSAM2 update with the factors added since the last one.

        iSAM2 takes one Gauss-Newton step per update, and the robust kernels'
        weights change only on relinearisation, so a large correction (a slip
        the fixes reveal) is iterated until the newest pose moves less than
        ``tolerance_m``.
        """
        self.isam.update(self._graph, self._values)
        self._graph = self._g.NonlinearFactorGraph()
        self._values = self._g.Values()
        newest = self._key(len(self.keyframes) - 1)
        previous = self._matrix(self.isam.calculateEstimatePose3(newest))
        for _ in range(max_extra_iterations):
            self.isam.update()
            current = self._matrix(self.isam.calculateEstimatePose3(newest))
            if np.linalg.norm(current[:3, 3] - previous[:3, 3]) < tolerance_m:
                break
            previous = current
        for kf in self.active_keyframes():
            self.estimate[kf.key] = self._matrix(
                self.isam.calculateEstimatePose3(self._key(kf.key))
            )
        self._marginal_cache = {}
        window = self.params.window_keyframes
        if len(self.keyframes) - self._base > 2 * window:
            self._rebase(len(self.keyframes) - window)

    def active_keyframes(self) -> list:
        """The latest ``window_keyframes`` keyframes: the ones read back and watched for re-fusion
        (older ones keep their last estimate; a fix far away barely moves them)."""
        return self.keyframes[-self.params.window_keyframes :]

    def marginal_or_none(self, index: int) -> np.ndarray | None:
        try:
            return self.marginal(index)
        except (RuntimeError, IndexError):  # a keyframe not yet in the Bayes tree
            return None

    def marginal(self, index: int) -> np.ndarray:
        if index < self._base:
            if index not in self._frozen_marginals:
                raise IndexError(f"keyframe {index} is too old: its marginal is no longer kept")
            return self._frozen_marginals[index]
        if index not in self._marginal_cache:
            self._marginal_cache[index] = np.asarray(self.isam.marginalCovariance(self._key(index)))
        return self._marginal_cache[index]

    # --------------------------------------------------------------- queries

    def pose_at(self, odometry_pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The smoothed pose and covariance for the current odometry pose: newest keyframe + odometry delta."""
        index = len(self.keyframes) - 1
        kf = self.keyframes[index]
        delta = invert(kf.odometry) @ odometry_pose
        T = self.estimate[index] @ delta
        cov = self.marginal(index).copy()
        dist = float(np.hypot(*delta[:2, 3]))
        p = self.params
        s_xy = p.odometry_fraction * dist
        s_yaw = p.odometry_yaw_rad_per_m * dist
        cov += np.diag([0.0, 0.0, s_yaw**2, s_xy**2, s_xy**2, 0.0])
        return T, cov

    def moved_keyframes(self, translation_m: float, rotation_rad: float) -> list[int]:
        """Keyframes whose estimate moved past the thresholds since their frames were fused."""
        from travmap.frames import so3_log

        moved = []
        for kf in self.active_keyframes():
            if kf.fused_pose is None:
                continue
            d = invert(kf.fused_pose) @ self.estimate[kf.key]
            if (
                np.linalg.norm(d[:3, 3]) > translation_m
                or np.linalg.norm(so3_log(d[:3, :3])) > rotation_rad
            ):
                moved.append(kf.key)
        return moved

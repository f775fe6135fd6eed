"""The pybullet world: a wall of any inclination and a CROMSCI-like robot held by its adhesion model.

Frames: the pybullet world frame IS the map frame M (x along the wall, y up
the wall, z the wall normal toward the robot). The wall is a collision
heightfield in the world x-y plane; the wall's inclination enters only
through the gravity vector, which is g times the map-frame gravity direction
of the georeference (so floors, walls and overhangs need no rotated terrain).

The robot: a chassis disc of the outer seal's radius (mass and inertia from
:class:`RobotGeometry`: the disc's inertia at the configured mass, its centre
of gravity at ``cog_height_m``), and three wheel units at ``wheel_circle_radius_m``,
each a steering joint (about body z) carrying a driven spherical wheel: an
omnidirectional swerve drive. Every adhesion step the seal/chamber/pump model
(:mod:`travmap.adhesion.physics`) is evaluated on the TRUE wall at the current
planar pose; its net suction (chamber force minus the seal's elastic reaction)
is applied to the chassis at the point that reproduces the model's moment, and
the seal's friction opposes the chassis' motion. Wheel loads and wheel
friction then come from pybullet's contacts.

Physics resolution: the collision heightfield has ``physics_resolution_m`` cells
(default 10 mm). The wheels only need the wall's macro shape (steps, spalls,
waviness); everything finer acts through the adhesion model, which reads the
full-resolution wall. 10 mm keeps the heightfield of a 2 m x 3 m wall at
200 x 300 samples: fast contacts and a small mesh for the renderer.

A drop-off is a physical event. It is recorded when the dynamics show it
(the robot slides downhill against its command, its wheels leave the wall, or
it tips), or when the quasi-static model's drop-off condition (slip, detach, or
wheel lift-off with climbing impossible) holds for ``dropoff_persistence_s``:
the rigid-body dynamics cannot show a seal peeling off by themselves.

Tethered (``sim.tethered``): the robot hangs on a safety-rope rig, as when data
are collected on a wall that could throw it off. The rig holds the chassis with
the suction of a sound wall (the setpoint underpressure on every chamber, applied
at the chambers' centroid) whatever the surface does to the seal; the adhesion
model still runs at every adhesion step (:attr:`World.adhesion`). Each drop-off
the untethered robot would have had (a slide, a tip, a lift, or the model's
condition held for ``dropoff_persistence_s``, again every such span while it
lasts) is counted in :attr:`World.rope_holds` instead of ending the mission, and
:attr:`World.drop_off` stays None. A mission starts on the same rope until the runner
lets go of it (:meth:`World.release_rope`, ``mission.release_check_s``).
"""

from __future__ import annotations

import math

import numpy as np

from travmap.adhesion.physics import (
    GRAVITY_M_S2,
    AdhesionResult,
    PreparedWall,
    evaluate_uniform_gaps,
)
from travmap.frames import Georeference, angle_difference_rad
from travmap.sim.events import DropOffEvent
from travmap.sim.fields import downsample_mean
from travmap.sim.surfaces import Wall
from travmap.sim.truth import TrueAdhesion

SLIDE_THRESHOLD_M = 0.03
STEER_FIRST_TOLERANCE_RAD = math.radians(10.0)
TIP_THRESHOLD_RAD = math.radians(20.0)
LIFT_THRESHOLD_M = 0.05
SOUND_WALL_GAP_M = 50e-6  # the "smooth" reference scenario of specs/adhesion_model.md 5.12


class World:
    """A pybullet (DIRECT) simulation of the robot on a wall. Call :meth:`close` when done."""

    def __init__(self, wall: Wall, config, prepared: PreparedWall | None = None):
        import pybullet

        self.p = pybullet
        self.config = config
        self.sim = config.sim
        self.geometry = config.robot
        self.wall = wall
        self.truth = TrueAdhesion(wall, config, prepared)
        self.prepared = self.truth.prepared
        geo = Georeference.from_config(config.georeference)
        self.inclination_rad = geo.inclination_rad
        self.downhill = self.truth.downhill_map
        self.gravity_map = GRAVITY_M_S2 * geo.gravity_direction_map
        self.client = pybullet.connect(pybullet.DIRECT)
        p, cid = pybullet, self.client
        p.resetSimulation(physicsClientId=cid)
        p.setGravity(*self.gravity_map, physicsClientId=cid)
        self.dt = 1.0 / self.sim.physics_rate_hz
        p.setTimeStep(self.dt, physicsClientId=cid)
        p.setPhysicsEngineParameter(numSolverIterations=50, physicsClientId=cid)
        self.terrain = self._make_terrain()
        self.robot, self.steer_joints, self.wheel_joints = self._make_robot()
        ring = 0.5 * (
            self.geometry.outer_seal_inner_radius_m + self.geometry.outer_seal_outer_radius_m
        )
        angles = np.linspace(0.0, 2 * math.pi, 36, endpoint=False)
        self._seal_points_body = np.stack(
            [ring * np.cos(angles), ring * np.sin(angles), np.zeros(36)], axis=1
        )
        self._seal_area_per_point = (
            math.pi
            * (
                self.geometry.outer_seal_outer_radius_m**2
                - self.geometry.outer_seal_inner_radius_m**2
            )
            / 36
        )
        self._seal_damping = 200.0  # N s/m per spring: critically damps the chassis on the seal
        # The chassis never touches the wall in the model (the seal spans the clearance and acts
        # through the adhesion model); testing its 0.8 m disc against thousands of heightfield
        # triangles would triple the cost of every step. Only the wheels collide.
        p.setCollisionFilterPair(self.robot, self.terrain, -1, -1, 0, physicsClientId=cid)
        self.time_s = 0.0
        self._step = 0
        self._adhesion_every = max(
            int(round(self.sim.physics_rate_hz / self.sim.adhesion_rate_hz)), 1
        )
        self.adhesion: AdhesionResult | None = None
        self._suction = (0.0, np.zeros(2), 0.0)
        self._model_drop_since: float | None = None
        self._command = (0.0, 0.0, 0.0)
        self._velocity_integral = np.zeros(3)
        self._brake_angles: list[float | None] = [None, None, None]
        self._steer_targets: list[float | None] = [None, None, None]  # last steering targets (rad)
        self._unexpected_downhill_m = 0.0
        self.drop_off: DropOffEvent | None = None
        self.n_adhesion_evaluations = 0
        # tethered: times the rope caught the robot (a drop-off it would have had)
        self.rope_holds = 0
        self._rope_suction = self._sound_wall_suction() if self.sim.tethered else None

    # ------------------------------------------------------------------ construction

    def _make_terrain(self) -> int:
        p, cid = self.p, self.client
        factor = max(int(round(self.sim.physics_resolution_m / self.wall.resolution_m)), 1)
        heights = downsample_mean(self.wall.heights_m, factor)
        res = self.wall.resolution_m * factor
        ny, nx = heights.shape
        # numHeightfieldRows counts samples along x (the fast index of hm[y, x]).
        shape = p.createCollisionShape(
            p.GEOM_HEIGHTFIELD,
            meshScale=[res, res, 1.0],
            heightfieldData=heights.ravel().tolist(),
            numHeightfieldRows=nx,
            numHeightfieldColumns=ny,
            physicsClientId=cid,
        )
        # Bullet centres the grid and re-centres heights around (min + max) / 2.
        base = [
            self.wall.origin_m[0] + 0.5 * nx * res,
            self.wall.origin_m[1] + 0.5 * ny * res,
            0.5 * (float(heights.min()) + float(heights.max())),
        ]
        terrain = p.createMultiBody(0, shape, basePosition=base, physicsClientId=cid)
        p.changeDynamics(terrain, -1, lateralFriction=1.0, physicsClientId=cid)
        self.terrain_resolution_m = res
        self.terrain_heights = heights
        return terrain

    def _make_robot(self) -> tuple[int, list[int], list[int]]:
        p, cid, g, s = self.p, self.client, self.geometry, self.sim
        r_wheel = g.wheel_radius_m
        chassis_h = 0.06
        self._base_height = (
            s.chassis_clearance_m + 0.5 * chassis_h
        )  # chassis centre above the wall plane
        chassis = p.createCollisionShape(
            p.GEOM_CYLINDER,
            radius=g.outer_seal_outer_radius_m,
            height=chassis_h,
            physicsClientId=cid,
        )
        visual = p.createVisualShape(
            p.GEOM_CYLINDER,
            radius=g.outer_seal_outer_radius_m,
            length=chassis_h,
            rgbaColor=[0.2, 0.4, 0.8, 1.0],
            physicsClientId=cid,
        )
        wheel = p.createCollisionShape(p.GEOM_SPHERE, radius=r_wheel, physicsClientId=cid)
        wheel_mass, steer_mass = 1.5, 0.5
        base_mass = g.mass_kg - 3 * (wheel_mass + steer_mass)
        z_wheel = r_wheel - self._base_height  # wheel centre in the base frame
        masses, col, vis, pos, orn, inert_pos, inert_orn, parents, types, axes = (
            [] for _ in range(10)
        )
        for k in range(3):
            x, y = g.wheel_positions_m[k]
            # steering link: a revolute joint about body z at the wheel
            masses.append(steer_mass)
            col.append(-1)
            vis.append(-1)
            pos.append([float(x), float(y), z_wheel])
            orn.append([0, 0, 0, 1])
            inert_pos.append([0, 0, 0])
            inert_orn.append([0, 0, 0, 1])
            parents.append(0)
            types.append(p.JOINT_REVOLUTE)
            axes.append([0, 0, 1])
            # wheel: a revolute joint about the steering link's y (the axle)
            masses.append(wheel_mass)
            col.append(wheel)
            vis.append(-1)
            pos.append([0, 0, 0])
            orn.append([0, 0, 0, 1])
            inert_pos.append([0, 0, 0])
            inert_orn.append([0, 0, 0, 1])
            parents.append(len(masses) - 1)
            types.append(p.JOINT_REVOLUTE)
            axes.append([0, 1, 0])
        cog = [g.cog_offset_m[0], g.cog_offset_m[1], g.cog_height_m - self._base_height]
        # pybullet reports and sets the base's CENTRE OF MASS, not its link frame: keep the offset.
        self._inertial_offset = np.asarray(cog, dtype=float)
        robot = p.createMultiBody(
            baseMass=base_mass,
            baseCollisionShapeIndex=chassis,
            baseVisualShapeIndex=visual,
            basePosition=[0, 0, self._base_height],
            baseInertialFramePosition=cog,
            linkMasses=masses,
            linkCollisionShapeIndices=col,
            linkVisualShapeIndices=vis,
            linkPositions=pos,
            linkOrientations=orn,
            linkInertialFramePositions=inert_pos,
            linkInertialFrameOrientations=inert_orn,
            linkParentIndices=parents,
            linkJointTypes=types,
            linkJointAxis=axes,
            physicsClientId=cid,
        )
        steer = [0, 2, 4]
        wheels = [1, 3, 5]
        for j in wheels:
            p.changeDynamics(
                robot,
                j,
                lateralFriction=self.config.adhesion.wheel_friction,
                spinningFriction=0.001,
                rollingFriction=0.0,
                # Bullet's friction drift correction: without it a braked robot whose friction
                # holds with hundreds of N to spare crept down a vertical wall (1 cm in 17 s)
                frictionAnchor=1,
                physicsClientId=cid,
            )
        p.changeDynamics(
            robot,
            -1,
            lateralFriction=self.config.adhesion.seal_friction,
            linearDamping=0.0,
            angularDamping=0.0,
            physicsClientId=cid,
        )
        for j in steer:  # no collision shape, so give the steering links a real inertia
            p.changeDynamics(robot, j, localInertiaDiagonal=[1e-3, 1e-3, 1e-3], physicsClientId=cid)
        for j in steer + wheels:
            p.setJointMotorControl2(robot, j, p.VELOCITY_CONTROL, force=0, physicsClientId=cid)
        return robot, steer, wheels

    # ------------------------------------------------------------------ the rope

    @property
    def on_rope(self) -> bool:
        """Whether the safety rope holds the robot (tethered, or not yet let go at the start)."""
        return self._rope_suction is not None

    def hold_on_rope(self) -> None:
        """Hang the robot on the rope: it is held with a sound wall's suction from now on."""
        self._rope_suction = self._sound_wall_suction()

    def release_rope(self) -> None:
        """Let go of the rope (not when the whole run is ``sim.tethered``)."""
        if not self.sim.tethered:
            self._rope_suction = None

    # ------------------------------------------------------------------ state

    def surface_heights(self, x_m: np.ndarray, y_m: np.ndarray) -> np.ndarray:
        """Heights of the collision terrain at map points (m), nearest cell, clamped to the wall."""
        res = self.terrain_resolution_m
        ny, nx = self.terrain_heights.shape
        col = np.clip((np.asarray(x_m) - self.wall.origin_m[0]) / res, 0, nx - 1).astype(np.int64)
        row = np.clip((np.asarray(y_m) - self.wall.origin_m[1]) / res, 0, ny - 1).astype(np.int64)
        return self.terrain_heights[row, col]

    def surface_height(self, x_m: float, y_m: float) -> float:
        """Height of the collision terrain at (x, y) (m), nearest cell."""
        return float(self.surface_heights(np.array([x_m]), np.array([y_m]))[0])

    def reset(self, x_m: float, y_m: float, yaw_rad: float) -> None:
        """Place the robot at a planar pose, wheels on the wall, at rest."""
        z = self.surface_height(x_m, y_m) + self._base_height + 0.002
        orn = self.p.getQuaternionFromEuler([0, 0, yaw_rad])
        R = np.asarray(self.p.getMatrixFromQuaternion(orn)).reshape(3, 3)
        com = np.array([x_m, y_m, z]) + R @ self._inertial_offset
        self.p.resetBasePositionAndOrientation(
            self.robot, com.tolist(), orn, physicsClientId=self.client
        )
        self.p.resetBaseVelocity(self.robot, [0, 0, 0], [0, 0, 0], physicsClientId=self.client)
        for j in self.steer_joints + self.wheel_joints:
            self.p.resetJointState(self.robot, j, 0.0, 0.0, physicsClientId=self.client)
        self._unexpected_downhill_m = 0.0
        self._model_drop_since = None
        self.drop_off = None
        self._brake_angles = [None, None, None]  # the joints were just reset to 0
        self.command(0.0, 0.0, 0.0)  # wheels braked
        self._update_adhesion()

    def base_state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(chassis frame origin (3,), rotation R_map_body (3, 3), linear velocity of the centre of
        mass (3,), angular velocity (3,)), all in M."""
        com, orn = self.p.getBasePositionAndOrientation(self.robot, physicsClientId=self.client)
        lin, ang = self.p.getBaseVelocity(self.robot, physicsClientId=self.client)
        R = np.asarray(self.p.getMatrixFromQuaternion(orn)).reshape(3, 3)
        return np.asarray(com) - R @ self._inertial_offset, R, np.asarray(lin), np.asarray(ang)

    def planar_pose(self) -> np.ndarray:
        """(x, y, yaw) of the robot centre on the wall plane (m, m, rad)."""
        pos, R, _, _ = self.base_state()
        centre = pos - R[:, 2] * self._base_height  # the body origin on the wall plane
        return np.array([centre[0], centre[1], math.atan2(R[1, 0], R[0, 0])])

    def T_map_body(self) -> np.ndarray:
        """The robot's pose as a 4x4 transform, body origin on the wall plane."""
        pos, R, _, _ = self.base_state()
        T = np.eye(4)
        T[:3, :3] = R
        T[:3, 3] = pos - R[:, 2] * self._base_height
        return T

    # ------------------------------------------------------------------ stepping

    def command(self, vx_m_s: float, vy_m_s: float, omega_rad_s: float) -> None:
        """Body-frame velocity command (m/s, m/s, rad/s), tracked by a PI loop on the measured motion."""
        if (vx_m_s, vy_m_s, omega_rad_s) == (0.0, 0.0, 0.0) or self._command == (0.0, 0.0, 0.0):
            self._velocity_integral = np.zeros(3)
        self._command = (vx_m_s, vy_m_s, omega_rad_s)
        self._drive(vx_m_s, vy_m_s, omega_rad_s)

    def _track_velocity(self) -> None:
        """PI correction of the wheel targets so that the body follows the command.

        pybullet's velocity motors are soft constraints that undershoot under load
        (about 25 % here); a motor controller on a real robot closes this loop.
        """
        if self._command == (0.0, 0.0, 0.0):
            return
        _, R, lin, ang = self.base_state()
        measured = np.array([*(R[:, :2].T @ lin)[:2], float(ang @ R[:, 2])])
        error = np.asarray(self._command) - measured
        self._velocity_integral = np.clip(
            self._velocity_integral + error / self.sim.adhesion_rate_hz, -0.2, 0.2
        )
        corrected = np.asarray(self._command) + 0.5 * error + 2.0 * self._velocity_integral
        self._drive(*corrected)

    def _drive(self, vx_m_s: float, vy_m_s: float, omega_rad_s: float) -> None:
        """Inverse kinematics of the swerve drive: steering angles and wheel speeds.

        Steer first: while any wheel's steering is more than STEER_FIRST_TOLERANCE_RAD from its
        target, every wheel steers with its wheel braked (wheels driven while others still turn
        scrub, and on a wall that shoves the robot downhill: 6 mm in the first 50 ms of a turn
        in place); then each drives with cosine compensation (only along where it points)."""
        p, cid = self.p, self.client
        r_wheel = self.geometry.wheel_radius_m
        # per wheel: (steering target or None (brake), wheel speed m/s, steering error rad,
        # measured steering angle rad)
        plans = []
        for k, sj in enumerate(self.steer_joints):
            x, y = self.geometry.wheel_positions_m[k]
            vx, vy = vx_m_s - omega_rad_s * y, vy_m_s + omega_rad_s * x
            speed = math.hypot(vx, vy)
            current = p.getJointState(self.robot, sj, physicsClientId=cid)[0]
            if speed < 1e-6:
                plans.append((None, 0.0, 0.0, current))
                continue
            angle = math.atan2(vy, vx)
            # The wheel rolls either way: of the two steering angles take the one nearer the
            # last target (not the measured angle, which jitters).
            reference = self._steer_targets[k]
            reference = current if reference is None else reference
            diff = angle_difference_rad(angle, reference)
            if abs(diff) > math.pi / 2:
                diff, speed = diff - math.copysign(math.pi, diff), -speed
            target = reference + diff
            plans.append((target, speed, target - current, current))
        steering = any(abs(err) > STEER_FIRST_TOLERANCE_RAD for _, _, err, _ in plans)
        for k, (sj, wj) in enumerate(zip(self.steer_joints, self.wheel_joints, strict=True)):
            target, speed, err, current = plans[k]
            if target is None or steering:
                # Brake: lock the wheel at its angle (a velocity target of zero is a soft
                # constraint in pybullet and lets a loaded robot creep down the wall).
                steer_to = current if target is None else target
                self._steer_targets[k] = steer_to
                self._steer(sj, steer_to)
                if self._brake_angles[k] is None:
                    self._brake_angles[k] = p.getJointState(self.robot, wj, physicsClientId=cid)[0]
                p.setJointMotorControl2(
                    self.robot,
                    wj,
                    p.POSITION_CONTROL,
                    targetPosition=self._brake_angles[k],
                    force=self.sim.wheel_torque_nm,
                    physicsClientId=cid,
                )
                continue
            self._brake_angles[k] = None
            self._steer_targets[k] = target
            self._steer(sj, target)
            p.setJointMotorControl2(
                self.robot,
                wj,
                p.VELOCITY_CONTROL,
                targetVelocity=speed * max(math.cos(err), 0.0) / r_wheel,
                force=self.sim.wheel_torque_nm,
                physicsClientId=cid,
            )

    def _steer(self, joint: int, angle_rad: float) -> None:
        """Position-control a steering joint to an angle (rad)."""
        self.p.setJointMotorControl2(
            self.robot,
            joint,
            self.p.POSITION_CONTROL,
            targetPosition=angle_rad,
            force=200,
            maxVelocity=4.0,
            physicsClientId=self.client,
        )

    def _update_adhesion(self) -> None:
        pose = self.planar_pose()
        if not self.truth.seal_on_wall(pose[None, :2])[0]:
            # Off the wall: no seal, no suction.
            self.adhesion = None
            self._suction = (0.0, np.zeros(2), 0.0)
            return
        result = self.truth.at(pose[None, :])
        self.n_adhesion_evaluations += 1
        self.adhesion = result
        if self._rope_suction is not None:
            self._suction = self._rope_suction
            return
        suction = float(result.f_chamber[0])
        point = result.moment_chamber[0] / suction if suction > 1.0 else np.zeros(2)
        self._suction = (suction, np.clip(point, -0.4, 0.4), float(result.n_seal[0]))

    def _sound_wall_suction(self) -> tuple[float, np.ndarray, float]:
        """(chamber force N, its point in B (m), seal load N) on a sound wall: every outer seal
        arc with the smooth reference gap of the adhesion spec (50 um), the regulators at u_set."""
        n_outer = self.geometry.n_outer_chambers
        sound = evaluate_uniform_gaps(
            np.full((1, n_outer), SOUND_WALL_GAP_M),
            self.geometry,
            self.config.adhesion,
            self.inclination_rad,
        )
        force = float(sound.f_chamber[0])
        return force, sound.moment_chamber[0] / force, float(sound.n_seal[0])

    def _seal_springs(
        self, pos: np.ndarray, R: np.ndarray, lin: np.ndarray, ang: np.ndarray
    ) -> None:
        """The seal's elastic reaction: springs around the ring, compressed by chassis-to-wall distance."""
        p, cid = self.p, self.client
        params = self.config.adhesion
        plane_origin = pos - R[:, 2] * self._base_height  # the body origin, on its wall plane
        points_world = plane_origin + self._seal_points_body @ R.T  # the seal ring on that plane
        ground = self.surface_heights(points_world[:, 0], points_world[:, 1])
        compression = params.lip_protrusion_m + ground - points_world[:, 2]
        velocity = lin + np.cross(ang, points_world - (pos + R @ self._inertial_offset))
        pressure = np.minimum(
            params.winkler_stiffness_pa_per_m * np.maximum(compression, 0.0),
            params.contact_pressure_cap_pa,
        )
        damping = np.where(compression > 0, -self._seal_damping * velocity[:, 2], 0.0)
        force = np.maximum(pressure * self._seal_area_per_point + damping, 0.0)
        total = float(force.sum())
        if total > 0:
            # Parallel forces (all along world z): one resultant at their force-weighted centre is exact.
            centre = force @ points_world / total
            p.applyExternalForce(
                self.robot,
                -1,
                [0.0, 0.0, total],
                centre.tolist(),
                p.WORLD_FRAME,
                physicsClientId=cid,
            )

    def _apply_forces(self) -> None:
        p, cid = self.p, self.client
        suction, point, n_seal = self._suction
        pos, R, lin, ang = self.base_state()
        if suction != 0.0:
            at = pos + R @ np.array([point[0], point[1], 0.0])
            p.applyExternalForce(
                self.robot,
                -1,
                (-suction * R[:, 2]).tolist(),
                at.tolist(),
                p.WORLD_FRAME,
                physicsClientId=cid,
            )
        if self.adhesion is not None:
            self._seal_springs(pos, R, lin, ang)
        # Seal friction opposes the in-plane motion (regularised below 1 cm/s).
        v = lin - R[:, 2] * np.dot(lin, R[:, 2])
        speed = float(np.linalg.norm(v))
        if n_seal > 0 and speed > 1e-9:
            f = -self.config.adhesion.seal_friction * n_seal * v / max(speed, 0.01)
            com = pos + R @ self._inertial_offset
            p.applyExternalForce(
                self.robot, -1, f.tolist(), com.tolist(), p.WORLD_FRAME, physicsClientId=cid
            )

    def step(self) -> None:
        """Advance one physics step (1 / physics_rate_hz s)."""
        if self._step % self._adhesion_every == 0:
            self._update_adhesion()
            self._check_drop_off()
            self._track_velocity()
        self._apply_forces()
        self.p.stepSimulation(physicsClientId=self.client)
        self._step += 1
        self.time_s = self._step * self.dt

    def advance(self, duration_s: float) -> None:
        for _ in range(max(int(round(duration_s / self.dt)), 1)):
            self.step()

    # ------------------------------------------------------------------ drop-off

    def _check_drop_off(self) -> None:
        if self.drop_off is not None:
            return
        pose = self.planar_pose()
        pos, R, lin, _ = self.base_state()
        result = self.adhesion
        if result is None:
            causes = ["off the wall"]
        else:
            causes = result.cause_names(0) or [
                name for name, m in result.margins.items() if m[0] < 0 and name != "drive"
            ]
        s_a = float(result.s_a[0]) if result is not None else 1.0
        symptom = None
        # Tipping: the body's z axis turns away from the wall normal.
        if math.acos(float(np.clip(R[2, 2], -1.0, 1.0))) > TIP_THRESHOLD_RAD:
            symptom = "tipped"
        # Detachment: the wheels leave the wall.
        lift = pos[2] - self._base_height - self.surface_height(pose[0], pose[1])
        if lift > LIFT_THRESHOLD_M:
            symptom = "detached"
        # Sliding: downhill motion the command does not ask for, accumulated while it lasts.
        down = np.asarray(self.downhill)
        if np.linalg.norm(down) > 0:
            commanded = max(float(np.dot(self._world_velocity_command(R), down)), 0.0)
            actual = float(np.dot(lin[:2], down))
            self._unexpected_downhill_m = max(
                self._unexpected_downhill_m
                + (actual - commanded - 0.005) / self.sim.adhesion_rate_hz,
                0.0,
            )
            if self._unexpected_downhill_m > SLIDE_THRESHOLD_M:
                symptom = "slid"
        if result is not None and result.drop_off[0]:
            if self._model_drop_since is None:
                self._model_drop_since = self.time_s
            elif (
                self.time_s - self._model_drop_since >= self.sim.dropoff_persistence_s
                and symptom is None
            ):
                symptom = "adhesion lost"
        else:
            self._model_drop_since = None
        if result is None and symptom is None:
            symptom = "off the wall"
        if symptom is not None and self._rope_suction is not None:
            self.rope_holds += 1
            self._model_drop_since = None
            self._unexpected_downhill_m = 0.0
            return
        if symptom is not None:
            margins = {} if result is None else {k: float(v[0]) for k, v in result.margins.items()}
            if result is not None and result.flags["stalled"][0]:
                causes = [*causes, "stall"]  # a wheel meets an edge the drive cannot push it over
            if not causes:
                causes = ["locomotion"]  # every adhesion margin positive: traction or steering
            self.drop_off = DropOffEvent(
                self.time_s,
                tuple(float(v) for v in pose),
                symptom,
                causes,
                s_a,
                margins,
                float(result.fz[0]) if result is not None else float("nan"),
                tuple(float(c) for c in self._command),
            )

    def _world_velocity_command(self, R: np.ndarray) -> np.ndarray:
        vx, vy, _ = self._command
        return R[:2, :2] @ np.array([vx, vy])

    # ------------------------------------------------------------------ lifetime

    def close(self) -> None:
        if self.client is not None:
            try:
                self.p.disconnect(physicsClientId=self.client)
            finally:
                self.client = None

    def __enter__(self) -> World:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

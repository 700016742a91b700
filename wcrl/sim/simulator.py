"""The PyBullet wheelchair simulator: one client, one world, one chair (Sec. 3.3).

:class:`WheelchairSim` owns a DIRECT PyBullet client. Per control period (0.05 s, Sec. 4.6.2) it
ramps the commanded (v, w) toward the target under the acceleration limits, turns it into wheel
speeds (Eq. 3.17) for velocity-controlled drive motors, runs the finer physics steps, and reads
the sensors: range sensors (one ``rayTestBatch``), wheel-encoder odometry (Eq. 4.17-4.19), IMU
(roll, pitch, yaw) and the chassis bumper. It is framework-free (NumPy in, NumPy out); the TorchRL
env and the gymnasium wrapper are thin adapters over it.
"""
from __future__ import annotations

import math
import operator
import os
import tempfile
import time
from dataclasses import dataclass
from typing import Mapping

import numpy as np
import pybullet as pb

from ..options import dataclass_from_mapping
from .builder import ROBOT_GROUP, WORLD_GROUP, BuiltWorld, build_world
from .procedural import ArenaLayout, build_arena_obstacles, sample_arena
from .robot import RobotParams, cuboid_inertia, wheel_speeds, wheelchair_urdf
from .sensors import RangeSensorConfig, RayLayout, build_layout
from .world import Pose2D, World


@dataclass
class PhysicsConfig:
    """Simulation timing. ``control_period`` is the agent's step (20 Hz, Sec. 4.6.2)."""

    time_step: float = 0.01  # physics step, s (5 sub-steps per control period)
    control_period: float = 0.05
    solver_iterations: int = 20
    gravity: float = 9.81

    @classmethod
    def from_mapping(cls, cfg):
        out = dataclass_from_mapping(cls, cfg, "physics")
        if not (out.time_step > 0 and out.control_period >= out.time_step and out.solver_iterations >= 1):
            raise ValueError("physics needs time_step > 0, control_period >= time_step, solver_iterations >= 1")
        return out


@dataclass
class RandomizationConfig:
    """Domain randomisation switches (Sec. 4.6.2, docs/thesis_notes.md §5). All off by default.

    ``mass_range``: chassis mass resampled uniformly from [lo, hi] kg every ``resample_every``
    episodes, with the inertia recomputed by Eq. 3.16. ``period_jitter_mean``: each control period
    lasts ``control_period + Exp(mean)`` seconds (0.01 s in the thesis). Sonar noise is the range
    sensor's ``noise_std`` (the ``randomization=sim2real`` config sets it to 0.015 m).
    """

    mass_range: tuple[float, float] | None = None
    resample_every: int = 10
    period_jitter_mean: float = 0.0

    @classmethod
    def from_mapping(cls, cfg):
        out = dataclass_from_mapping(cls, cfg, "randomization")
        if out.mass_range is not None:
            lo, hi = out.mass_range
            if not 0 < lo <= hi:
                raise ValueError(f"randomization.mass_range must be 0 < lo <= hi, got {out.mass_range}")
            out.mass_range = (float(lo), float(hi))
        if out.resample_every < 1 or out.period_jitter_mean < 0:
            raise ValueError("randomization needs resample_every >= 1 and period_jitter_mean >= 0")
        return out


_HIT_FRACTION = operator.itemgetter(2)  # rayTestBatch result: (body, link, fraction, position, normal)


class WheelchairSim:
    """A chair in a world. ``reset(pose)`` then ``step(action)``; both return a reading dict.

    Reading keys (NumPy, physical units): one array per range sensor group (``sonar``, ``lidar``),
    ``velocity`` [v, w] from odometry, ``odom_pose`` [x, y, yaw] integrated from the encoders,
    ``imu`` [roll, pitch, yaw] (pitch positive nose-up), ``true_pose`` [x, y, yaw] ground truth,
    ``contact`` (chassis bumper), ``clearance`` (smallest range reading of any sensor), ``z``
    (height of the axle above the floor), ``dt`` (the control period actually simulated).
    """

    def __init__(
        self,
        world: World,
        robot: RobotParams | None = None,
        range_sensors: Mapping[str, RangeSensorConfig] | None = None,
        physics: PhysicsConfig | None = None,
        randomization: RandomizationConfig | None = None,
        seed: int = 0,
    ):
        self.world = world
        self.robot = robot or RobotParams()
        self.physics = physics or PhysicsConfig()
        self.randomization = randomization or RandomizationConfig()
        sensors = dict(range_sensors) if range_sensors is not None else {"sonar": RangeSensorConfig()}
        if not sensors:
            raise ValueError("the chair needs at least one range sensor")
        self.layouts: dict[str, RayLayout] = {n: build_layout(n, c, self.robot) for n, c in sensors.items()}
        self.rng = np.random.default_rng(seed)
        self.client = pb.connect(pb.DIRECT)
        self._closed = False
        c = self.client
        pb.setGravity(0, 0, -self.physics.gravity, physicsClientId=c)
        pb.setPhysicsEngineParameter(fixedTimeStep=self.physics.time_step, numSolverIterations=self.physics.solver_iterations,
                                     deterministicOverlappingPairs=1, physicsClientId=c)
        self.built: BuiltWorld = build_world(c, world)
        self.arena: ArenaLayout | None = None
        self._load_robot()
        self._episodes = 0
        self._state_id = pb.saveState(physicsClientId=c)
        n_rays = sum(l.n_rays for l in self.layouts.values())
        self._ray_slices = {}
        start = 0
        for name, l in self.layouts.items():
            self._ray_slices[name] = slice(start, start + l.n_rays)
            start += l.n_rays
        self.n_rays = n_rays
        # rays are cast in the chassis's PyBullet frame (its centre of mass): constant arrays, so
        # no per-step transform (rayTestBatch's parentObjectUniqueId)
        self._ray_from_com = np.concatenate([l.origins for l in self.layouts.values()]) - self._com_offset
        self._ray_to_com = np.concatenate([l.ends for l in self.layouts.values()]) - self._com_offset
        self._cmd = [0.0, 0.0]
        #: set to a dict to accumulate seconds spent in stepSimulation ("physics") and
        #: rayTestBatch ("rays") (scripts/bench/bench_env.py); None (default) costs nothing
        self.profile: dict[str, float] | None = None

    # ------------------------------------------------------------------ setup
    def _load_robot(self) -> None:
        c = self.client
        fd, path = tempfile.mkstemp(suffix=".urdf")
        with os.fdopen(fd, "w") as fh:
            fh.write(wheelchair_urdf(self.robot))
        try:
            self.robot_id = pb.loadURDF(path, [0, 0, self.robot.wheel_radius], physicsClientId=c)
        finally:
            os.unlink(path)
        names = {pb.getJointInfo(self.robot_id, j, physicsClientId=c)[1].decode(): j for j in range(pb.getNumJoints(self.robot_id, physicsClientId=c))}
        self.wheel_joints = [names["left_wheel_joint"], names["right_wheel_joint"]]
        # joint index == child link index: the caster joints also address the caster links
        self.caster_joints = [j for n, j in names.items() if "caster" in n]
        self.n_joints = len(names)
        for j in range(-1, self.n_joints):
            pb.setCollisionFilterGroupMask(self.robot_id, j, ROBOT_GROUP, WORLD_GROUP, physicsClientId=c)
        ball = self.robot.caster_model == "ball"
        for j in self.caster_joints:
            if not ball:  # free-rolling swivel and wheel joints: disable the default motors
                pb.setJointMotorControl2(self.robot_id, j, pb.VELOCITY_CONTROL, targetVelocity=0, force=0, physicsClientId=c)
            friction = 0.0 if ball else self.robot.caster_friction
            pb.changeDynamics(self.robot_id, j, lateralFriction=friction, physicsClientId=c)
        for j in self.wheel_joints:
            pb.changeDynamics(self.robot_id, j, lateralFriction=self.robot.wheel_friction, physicsClientId=c)
        # base frame (URDF link frame at the axle) vs. PyBullet's base frame (centre of mass)
        self._com_offset = np.asarray(pb.getDynamicsInfo(self.robot_id, -1, physicsClientId=c)[3])
        self._com_offset_t = tuple(float(v) for v in self._com_offset)
        self.chassis_mass = self.robot.chassis_mass

    def set_world(self, world: World) -> None:
        """Rebuild this chair's PyBullet client around ``world`` (procedural and mixed-world training:
        each chair of a batched env lives in its own world, :class:`wcrl.tasks.navigation.WorldMix`).
        The chassis mass in use is kept."""
        if world is self.world:
            return
        c, mass = self.client, self.chassis_mass
        pb.resetSimulation(physicsClientId=c)
        pb.setGravity(0, 0, -self.physics.gravity, physicsClientId=c)
        pb.setPhysicsEngineParameter(fixedTimeStep=self.physics.time_step, numSolverIterations=self.physics.solver_iterations,
                                     deterministicOverlappingPairs=1, physicsClientId=c)
        self.world = world
        self.built = build_world(c, world)
        self.arena = None
        self._load_robot()
        if mass != self.robot.chassis_mass:
            self.set_chassis_mass(mass)
        self._state_id = pb.saveState(physicsClientId=c)

    def set_chassis_mass(self, chassis_mass: float) -> None:
        """Change the chassis mass and recompute its inertia with Eq. 3.16 (domain randomisation)."""
        r = self.robot
        total = chassis_mass + r.user_mass
        pb.changeDynamics(self.robot_id, -1, mass=total, localInertiaDiagonal=cuboid_inertia(total, r.length, r.width, r.height), physicsClientId=self.client)
        self.chassis_mass = chassis_mass

    def respawn_arena(self) -> ArenaLayout:
        """Re-sample the procedural obstacles (shared-control arena, Fig. 4.2)."""
        spec = self.world.procedural
        if spec is None:
            raise RuntimeError(f"world {self.world.name!r} has no procedural obstacles")
        for body in self.built.procedural_ids:
            pb.removeBody(body, physicsClientId=self.client)
        self.arena = sample_arena(spec, self.world, self.robot, self.rng)
        self.built.procedural_ids = build_arena_obstacles(self.client, self.arena)
        pb.removeState(self._state_id, physicsClientId=self.client)
        self._state_id = pb.saveState(physicsClientId=self.client)
        return self.arena

    # ------------------------------------------------------------------ queries
    def ground_height(self, x: float, y: float) -> float:
        """Height of the surface the chair would stand on at (x, y): the first floor, ramp or platform below
        5 m (a wall's or a table's top is looked through: a pose over a wall is not "on" it)."""
        top = 5.0
        for _ in range(8):
            hit = pb.rayTest([x, y, top], [x, y, -1.0], collisionFilterMask=WORLD_GROUP, physicsClientId=self.client)[0]
            if hit[0] < 0:
                return 0.0
            if hit[0] in self.built.ground_ids:
                return hit[3][2]
            top = hit[3][2] - 1e-3  # an obstacle: look below it
        return 0.0

    def pose_is_free(self, pose: Pose2D, margin: float = 0.05) -> bool:
        """Whether the chair placed at ``pose`` touches no obstacle (within ``margin`` metres)."""
        self._place(pose)
        for body in self.built.obstacle_ids + self.built.procedural_ids:
            if pb.getClosestPoints(self.robot_id, body, margin, linkIndexA=-1, physicsClientId=self.client):
                return False
        return True

    # ------------------------------------------------------------------ episode
    def _place(self, pose: Pose2D) -> None:
        c = self.client
        z = self.ground_height(pose.x, pose.y) + self.robot.wheel_radius + 0.005
        orn = pb.getQuaternionFromEuler([0, 0, pose.yaw])
        rot = np.asarray(pb.getMatrixFromQuaternion(orn)).reshape(3, 3)
        com = np.array([pose.x, pose.y, z]) + rot @ self._com_offset
        pb.resetBasePositionAndOrientation(self.robot_id, com.tolist(), orn, physicsClientId=c)
        pb.resetBaseVelocity(self.robot_id, [0, 0, 0], [0, 0, 0], physicsClientId=c)
        for j in range(self.n_joints):
            pb.resetJointState(self.robot_id, j, 0.0, 0.0, physicsClientId=c)

    def reset(self, pose: Pose2D) -> dict[str, np.ndarray]:
        """Put the chair at rest at ``pose`` (on the ground below it) and read the sensors."""
        rz = self.randomization
        if rz.mass_range is not None and self._episodes % rz.resample_every == 0:
            self.set_chassis_mass(float(self.rng.uniform(*rz.mass_range)))
        self._episodes += 1
        pb.restoreState(self._state_id, physicsClientId=self.client)
        if self.chassis_mass != self.robot.chassis_mass or rz.mass_range is not None:
            self.set_chassis_mass(self.chassis_mass)
        self._place(pose)
        # brakes on (motor commands persist across restoreState) and settle onto the wheels
        self._cmd = [0.0, 0.0]
        self._set_wheels(0.0, 0.0)
        for _ in range(4):
            pb.stepSimulation(physicsClientId=self.client)
        self._ticks = self._read_ticks()
        pos, yaw = self._true_pose()
        self._odom = (float(pos[0]), float(pos[1]), yaw)
        reading = self._read(dt=self.physics.control_period, d_ticks=(0, 0))
        return reading

    def _set_wheels(self, v: float, w: float) -> None:
        wl, wr = wheel_speeds(v, w, self.robot)
        f = self.robot.max_wheel_torque
        pb.setJointMotorControlArray(self.robot_id, self.wheel_joints, pb.VELOCITY_CONTROL, targetVelocities=[wl, wr], forces=[f, f], physicsClientId=self.client)

    def step(self, action) -> dict[str, np.ndarray]:
        """Apply a normalised action (v, w) in [-1, 1]^2 for one control period.

        The commanded (v, w) ramps toward the target by at most max_accel * time_step per
        physics step (the controller's acceleration limits), then becomes wheel speeds (Eq. 3.17).
        """
        r, ph = self.robot, self.physics
        tv, tw = float(action[0]) * r.max_linear_speed, float(action[1]) * r.max_angular_speed
        period = ph.control_period
        if self.randomization.period_jitter_mean > 0:
            period += float(self.rng.exponential(self.randomization.period_jitter_mean))
        n_sub = max(1, int(round(period / ph.time_step)))
        dv, dw = r.max_linear_accel * ph.time_step, r.max_angular_accel * ph.time_step
        c, cmd, prof = self.client, self._cmd, self.profile
        t0 = time.perf_counter() if prof is not None else 0.0
        for _ in range(n_sub):
            if cmd[0] != tv or cmd[1] != tw:
                cmd[0] += min(max(tv - cmd[0], -dv), dv)
                cmd[1] += min(max(tw - cmd[1], -dw), dw)
                self._set_wheels(cmd[0], cmd[1])
            pb.stepSimulation(physicsClientId=c)
        if prof is not None:
            prof["physics"] = prof.get("physics", 0.0) + time.perf_counter() - t0
        ticks = self._read_ticks()
        d_ticks = (ticks[0] - self._ticks[0], ticks[1] - self._ticks[1])
        self._ticks = ticks
        return self._read(dt=n_sub * ph.time_step, d_ticks=d_ticks)

    # ------------------------------------------------------------------ sensing
    def _read_ticks(self) -> tuple[float, float]:
        """Encoder counts of the (left, right) drive wheels."""
        left, right = pb.getJointStates(self.robot_id, self.wheel_joints, physicsClientId=self.client)
        scale = self.robot.encoder_ticks_per_rev / (2 * math.pi)
        return (math.floor(left[0] * scale), math.floor(right[0] * scale))

    def _true_pose(self):
        """Ground-truth (x, y, z) of the base frame (the axle midpoint) and yaw.

        PyBullet reports the centre of mass; the base frame is ``com - R @ com_offset``, with the
        rotation R applied to the constant offset in closed form (cheaper than building R)."""
        com, orn = pb.getBasePositionAndOrientation(self.robot_id, physicsClientId=self.client)
        self._orn = orn
        qx, qy, qz, qw = orn
        ox, oy, oz = self._com_offset_t
        # v' = v + 2 w (q x v) + 2 q x (q x v), q = (qx, qy, qz)
        tx, ty, tz = 2 * (qy * oz - qz * oy), 2 * (qz * ox - qx * oz), 2 * (qx * oy - qy * ox)
        rx = ox + qw * tx + (qy * tz - qz * ty)
        ry = oy + qw * ty + (qz * tx - qx * tz)
        rz = oz + qw * tz + (qx * ty - qy * tx)
        yaw = math.atan2(2 * (qw * qz + qx * qy), 1 - 2 * (qy * qy + qz * qz))
        return (com[0] - rx, com[1] - ry, com[2] - rz), yaw

    def _read(self, dt: float, d_ticks) -> dict[str, np.ndarray]:
        c = self.client
        pos, yaw = self._true_pose()
        # --- range sensors: all rays in one batch, in the chassis frame
        prof = self.profile
        t0 = time.perf_counter() if prof is not None else 0.0
        hits = pb.rayTestBatch(self._ray_from_com, self._ray_to_com, parentObjectUniqueId=self.robot_id, parentLinkIndex=-1,
                               collisionFilterMask=WORLD_GROUP, physicsClientId=c)
        if prof is not None:
            prof["rays"] = prof.get("rays", 0.0) + time.perf_counter() - t0
        fractions = np.fromiter(map(_HIT_FRACTION, hits), dtype=float, count=self.n_rays)
        out: dict[str, np.ndarray] = {}
        clearance = math.inf
        for name, layout in self.layouts.items():
            cfg = layout.config
            ranges = layout.reduce(fractions[self._ray_slices[name]])
            if cfg.noise_std > 0:
                ranges += self.rng.normal(0.0, cfg.noise_std, ranges.shape)
            np.clip(ranges, cfg.min_range, cfg.max_range, out=ranges)
            out[name] = ranges
            clearance = min(clearance, float(ranges.min()))
        # --- odometry from encoder ticks (Eq. 4.17-4.19), integrated at the mid-heading
        r = self.robot
        m_per_tick = 2 * math.pi * r.wheel_radius / r.encoder_ticks_per_rev  # Eq. 4.17
        d_left, d_right = float(d_ticks[0]), float(d_ticks[1])
        d_xy = m_per_tick / 2 * (d_right + d_left)  # Eq. 4.18
        d_th = m_per_tick / r.axle_track * (d_right - d_left)  # Eq. 4.19
        ox, oy, oth = self._odom
        th_mid = oth + d_th / 2
        oth += d_th
        self._odom = (ox + d_xy * math.cos(th_mid), oy + d_xy * math.sin(th_mid), math.atan2(math.sin(oth), math.cos(oth)))
        roll, pitch, _ = pb.getEulerFromQuaternion(self._orn)
        # --- bumper: any chassis contact with something that is not a drivable surface
        ground = self.built.ground_ids
        contact = any(ct[2] not in ground for ct in pb.getContactPoints(bodyA=self.robot_id, linkIndexA=-1, physicsClientId=c))
        out["velocity"] = np.array([d_xy / dt, d_th / dt])
        out["imu"] = np.array([roll, -pitch, yaw])  # pitch positive nose-up
        out["odom_pose"] = np.array(self._odom)
        out["true_pose"] = np.array([pos[0], pos[1], yaw])
        out["z"] = np.array([pos[2] - r.wheel_radius])
        out["contact"] = np.array([contact])
        out["clearance"] = np.array([clearance])
        out["dt"] = np.array([dt])
        return out

    def close(self) -> None:
        if not self._closed:
            try:
                pb.disconnect(physicsClientId=self.client)
            except pb.error:
                pass
            self._closed = True

    def __del__(self):  # pragma: no cover - best effort
        try:
            self.close()
        except Exception:
            pass

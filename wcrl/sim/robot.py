"""The simulated powered wheelchair: parameters, chassis inertia (Eq. 3.16) and URDF generation.

The model follows Sec. 3.3.3: a rear-wheel differential-drive chair with two free-rolling front
casters, sized like an Invacare Spectra XTR2 (docs/thesis_notes.md §1). The URDF is generated from a
:class:`RobotParams` so that domain randomisation (Sec. 4.6.2) can resample the mass and recompute
the inertia without a file on disk.

Frames: the base link *is* the chassis; its URDF frame sits at the drive-axle midpoint, at wheel
centre height, x forward, y left, z up (the ROS ``base_link`` convention for a differential drive).
All poses reported by the simulator refer to this frame, not to the centre of mass.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace
from typing import Any, Mapping
from ..options import dataclass_from_mapping


@dataclass(frozen=True)
class RobotParams:
    """Geometry, mass and drive limits of the chair. Defaults: Spectra XTR2-like (docs/thesis_notes.md §1).

    Lengths in metres, masses in kg, velocities in m/s and rad/s.
    """

    length: float = 1.10  #: overall chassis length, footrests included
    width: float = 0.64  #: overall width (the drive wheels sit inside it)
    height: float = 0.50  #: chassis collision-box height (seat, batteries, user's legs)
    ground_clearance: float = 0.08  #: chassis underside above the floor
    rear_overhang: float = 0.30  #: chassis length behind the drive axle
    chassis_mass: float = 120.0  #: chair frame and batteries
    user_mass: float = 80.0  #: seated user, lumped into the chassis body
    wheel_radius: float = 0.17  #: drive-wheel radius
    wheel_width: float = 0.08
    wheel_mass: float = 5.0
    axle_track: float = 0.56  #: distance d between the drive wheels (Eq. 3.17)
    caster_model: str = "ball"  #: ball (frictionless sphere, free in every direction) | swivel (fork + wheel)
    caster_radius: float = 0.10
    caster_x: float = 0.62  #: swivel axis position ahead of the drive axle
    caster_y: float = 0.22  #: swivel axis lateral offset
    caster_trail: float = 0.05  #: caster wheel centre behind its swivel axis
    caster_mass: float = 1.0
    max_linear_speed: float = 0.67  #: v for an action of 1 (Sec. 3.5.1)
    max_angular_speed: float = 1.3  #: w for an action of 1 (Sec. 3.5.1)
    max_linear_accel: float = 0.8  #: controller limit, m/s^2 (not in the thesis: docs/thesis_notes.md §1)
    max_angular_accel: float = 2.0  #: controller limit, rad/s^2 (not in the thesis)
    max_wheel_torque: float = 80.0  #: N m per drive wheel
    wheel_friction: float = 1.0
    caster_friction: float = 0.8
    encoder_ticks_per_rev: int = 4096  #: t_pr of Eq. 4.17

    @property
    def total_mass(self) -> float:
        return self.chassis_mass + self.user_mass

    @property
    def chassis_center(self) -> tuple[float, float, float]:
        """Chassis box centre in the base frame (axle midpoint at wheel-centre height)."""
        x = self.length / 2.0 - self.rear_overhang
        z = self.ground_clearance + self.height / 2.0 - self.wheel_radius
        return (x, 0.0, z)

    @classmethod
    def from_mapping(cls, cfg: Mapping[str, Any] | None) -> "RobotParams":
        """Build from a config mapping, rejecting unknown keys by name."""
        params = dataclass_from_mapping(cls, cfg, "robot")
        params.validate()
        return params

    def validate(self) -> None:
        if self.caster_model not in ("ball", "swivel"):
            raise ValueError(f"unknown caster_model {self.caster_model!r}; expected 'ball' or 'swivel'")
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == "caster_model":
                continue
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                if not (f.name == "caster_trail" and value == 0):
                    raise ValueError(f"robot parameter {f.name}={value!r} must be a positive number")
        if self.axle_track / 2 + self.wheel_width / 2 > self.width / 2 + 1e-9:
            raise ValueError("drive wheels stick out of the chassis: axle_track + wheel_width > width")
        if self.rear_overhang >= self.length:
            raise ValueError("rear_overhang must be shorter than the chassis length")

    def with_mass(self, chassis_mass: float) -> "RobotParams":
        return replace(self, chassis_mass=chassis_mass)


def cuboid_inertia(mass: float, length: float, width: float, height: float) -> tuple[float, float, float]:
    """Diagonal inertia of a solid cuboid, Eq. 3.16.

    The thesis writes the tensor for width w, height h, depth d; here the axes are the URDF ones
    (x along the ``length`` = the thesis's depth d, y along the width w, z up along the height h):
    I_xx = m (w^2 + h^2) / 12, I_yy = m (d^2 + h^2) / 12, I_zz = m (w^2 + d^2) / 12.
    """
    ixx = mass * (width**2 + height**2) / 12.0
    iyy = mass * (length**2 + height**2) / 12.0
    izz = mass * (width**2 + length**2) / 12.0
    return ixx, iyy, izz


def _cylinder_inertia(mass: float, radius: float, width: float) -> tuple[float, float, float]:
    """Solid cylinder whose axis is the link's y axis (a wheel)."""
    i_axis = 0.5 * mass * radius**2
    i_perp = mass * (3 * radius**2 + width**2) / 12.0
    return i_perp, i_axis, i_perp


def _inertial(mass: float, inertia: tuple[float, float, float], xyz=(0.0, 0.0, 0.0)) -> str:
    ixx, iyy, izz = inertia
    return (
        f'<inertial><origin xyz="{xyz[0]} {xyz[1]} {xyz[2]}"/><mass value="{mass}"/>'
        f'<inertia ixx="{ixx}" ixy="0" ixz="0" iyy="{iyy}" iyz="0" izz="{izz}"/></inertial>'
    )


def _wheel_link(name: str, mass: float, radius: float, width: float, color: str) -> str:
    # URDF cylinders lie along z; roll them by pi/2 so they lie along the link's y axis.
    # The collision cylinder is 1 cm wide: a wide flat cylinder touches the floor at a rim edge,
    # which moves the contact patch off the wheel centre and widens the effective axle track
    # (measured: turn in place 8 % slow with 8 cm wide collision wheels).
    rot = '<origin rpy="1.5707963 0 0"/>'
    visual = f'{rot}<geometry><cylinder radius="{radius}" length="{width}"/></geometry>'
    collision = f'{rot}<geometry><cylinder radius="{radius}" length="{min(width, 0.01)}"/></geometry>'
    return (
        f'<link name="{name}">{_inertial(mass, _cylinder_inertia(mass, radius, width))}'
        f'<visual>{visual}<material name="{color}"/></visual><collision>{collision}</collision></link>'
    )


def wheelchair_urdf(params: RobotParams) -> str:
    """The chair as a URDF string: chassis base link, two driven rear wheels, two front casters.

    ``caster_model="swivel"`` builds each caster as the real mechanism (a swivel joint about z with
    trail, then a free wheel joint); ``"ball"`` (the default) as a frictionless sphere, which rolls
    freely in every direction; the swivel chain costs ~20 % more physics time per step on the WST
    track (scripts/bench/bench_env.py robot.caster_model=swivel).
    """
    p = params
    cx, _, cz = p.chassis_center
    com = (cx * 0.6, 0.0, cz)  # mass biased over the drive axle (batteries, seated user)
    chassis_inertia = cuboid_inertia(p.total_mass, p.length, p.width, p.height)
    box = f'<origin xyz="{cx} 0 {cz}"/><geometry><box size="{p.length} {p.width} {p.height}"/></geometry>'
    parts = [
        '<?xml version="1.0"?><robot name="wheelchair">',
        '<material name="body"><color rgba="0.2 0.35 0.7 1"/></material>',
        '<material name="tyre"><color rgba="0.1 0.1 0.1 1"/></material>',
        f'<link name="chassis">{_inertial(p.total_mass, chassis_inertia, com)}'
        f'<visual>{box}<material name="body"/></visual><collision>{box}</collision></link>',
    ]
    for side, sign in (("left", 1.0), ("right", -1.0)):
        parts.append(_wheel_link(f"{side}_wheel", p.wheel_mass, p.wheel_radius, p.wheel_width, "tyre"))
        parts.append(
            f'<joint name="{side}_wheel_joint" type="continuous"><parent link="chassis"/>'
            f'<child link="{side}_wheel"/><origin xyz="0 {sign * p.axle_track / 2} 0"/>'
            '<axis xyz="0 1 0"/></joint>'
        )
        if p.caster_model == "ball":
            # A frictionless sphere fixed under the footrest: free to roll in every direction, like
            # a caster that has already swivelled (cheaper than the swivel chain).
            sphere = f'<geometry><sphere radius="{p.caster_radius}"/></geometry>'
            parts.append(
                f'<link name="{side}_caster_wheel">{_inertial(p.caster_mass, (1e-3, 1e-3, 1e-3))}'
                f'<visual>{sphere}<material name="tyre"/></visual><collision>{sphere}</collision></link>'
            )
            parts.append(
                f'<joint name="{side}_caster_mount" type="fixed"><parent link="chassis"/>'
                f'<child link="{side}_caster_wheel"/>'
                f'<origin xyz="{p.caster_x - p.caster_trail} {sign * p.caster_y} {p.caster_radius - p.wheel_radius}"/></joint>'
            )
            continue
        fork_mass = 0.2 * p.caster_mass
        parts.append(
            f'<link name="{side}_caster_fork">'
            f"{_inertial(fork_mass, (1e-3, 1e-3, 1e-3))}</link>"
        )
        parts.append(
            f'<joint name="{side}_caster_swivel" type="continuous"><parent link="chassis"/>'
            f'<child link="{side}_caster_fork"/><origin xyz="{p.caster_x} {sign * p.caster_y} 0"/>'
            '<axis xyz="0 0 1"/><dynamics damping="0.05"/></joint>'
        )
        parts.append(_wheel_link(f"{side}_caster_wheel", p.caster_mass, p.caster_radius, 0.05, "tyre"))
        parts.append(
            f'<joint name="{side}_caster_axle" type="continuous"><parent link="{side}_caster_fork"/>'
            f'<child link="{side}_caster_wheel"/>'
            f'<origin xyz="{-p.caster_trail} 0 {p.caster_radius - p.wheel_radius}"/>'
            '<axis xyz="0 1 0"/><dynamics damping="0.01"/></joint>'
        )
    parts.append("</robot>")
    return "".join(parts)


@dataclass(frozen=True)
class DriveCommand:
    """A velocity command in physical units."""

    v: float
    w: float


def action_to_command(action, params: RobotParams) -> DriveCommand:
    """Scale a normalised action (v, w) in [-1, 1]^2 to m/s and rad/s (Sec. 3.4.1, Actions)."""
    return DriveCommand(float(action[0]) * params.max_linear_speed, float(action[1]) * params.max_angular_speed)


def wheel_speeds(v: float, w: float, params: RobotParams) -> tuple[float, float]:
    """Inverse of Eq. 3.17: wheel angular speeds (left, right) in rad/s for body velocities v, w."""
    v_left = v - w * params.axle_track / 2.0
    v_right = v + w * params.axle_track / 2.0
    return v_left / params.wheel_radius, v_right / params.wheel_radius


__all__ = [
    "RobotParams",
    "DriveCommand",
    "cuboid_inertia",
    "wheelchair_urdf",
    "action_to_command",
    "wheel_speeds",
]

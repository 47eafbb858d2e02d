"""The MJCF world of one task, compiled once (spec sections 1, 4; pitfalls 4, 11, 12).

The reference recompiles the whole model at every reset (1-1.6 s, spec 9). Here a task's model is
compiled once, with every object the task can have; a reset only writes positions:

- free bodies (vases, gremlins, push box) and the robot through ``qpos``;
- objects that never move during an episode step (goal, hazards, buttons, pillars) are mocap bodies, so
  they are re-placed per world by ``mocap_pos``/``mocap_quat`` (buttons and pillars still collide);
- gremlins are welded to a mocap target that is moved before every substep (spec 4.5).

Everything the task logic reads after a step comes from ``sensordata``: the robot's observed sensors
first, then frame sensors (agent pose, object positions, vase velocities) and contact sensors
(``data="found"``) for every contact-based cost and for Button's goal test. One contiguous array per
world keeps the per-step Python work to a single copy.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from safeil.envs.robots import RobotSpec
from safeil.envs.tasks import VASE_SPEED_THRESHOLD, TaskSpec

GOAL_Z = {"Goal": 0.16, "Push": 0.16, "Button": 0.11}
HAZARD_Z = 0.02
BUTTON_Z = 0.1
PILLAR_Z = 0.5
VASE_Z = 0.1 - 4e-5
GREMLIN_Z = 0.1
SLEEP_TOLERANCE = VASE_SPEED_THRESHOLD / 10


def push_box_half_size(robot: RobotSpec) -> float:
    return 0.125 if robot.name == "Car" else 0.2


@dataclass
class SensorLayout:
    """Slices of ``sensordata`` (name -> (start, stop))."""

    slices: dict[str, tuple[int, int]] = field(default_factory=dict)
    size: int = 0

    def add(self, name: str, width: int) -> None:
        self.slices[name] = (self.size, self.size + width)
        self.size += width

    def view(self, sensordata: np.ndarray, name: str) -> np.ndarray:
        """``sensordata[..., start:stop]`` of block ``name``."""
        start, stop = self.slices[name]
        return sensordata[..., start:stop]


@dataclass
class World:
    """A compiled task model and the indices the task logic needs."""

    robot: RobotSpec
    spec: TaskSpec
    model: mujoco.MjModel
    xml: str
    sensors: SensorLayout
    mocap: dict[str, int]  # group -> first mocap row (rows of a group are contiguous)
    qpos_address: dict[str, int]  # "agent", "vase{i}", "gremlin{i}", "box" -> first qpos entry
    box_half_size: float


def _yaw_free_body(name: str, geoms: str, z: float, group: int) -> str:
    return f"""
    <body name="{name}" pos="0 0 {z:g}">
      <freejoint name="{name}"/>
      {geoms}
    </body>"""


def build_xml(robot: RobotSpec, spec: TaskSpec) -> str:
    """The MJCF text of ``robot`` doing ``spec`` (spec 4.1-4.2 and benchmarks/reference_data/NOTES.md).

    Bodies come in the order that fixes their qpos and mocap rows: vases, gremlins and the push box
    (free), then the gremlins' mocap targets, goal, hazards, buttons and pillars (mocap).
    """
    gremlin_bodies, gremlin_targets, gremlin_welds = _gremlin_parts(spec)
    free_bodies = _vase_bodies(spec) + gremlin_bodies + ([_push_box_body(robot)] if spec.box else [])
    mocap_bodies = gremlin_targets + _fixed_object_bodies(spec)
    return _mjcf(robot, spec, free_bodies, mocap_bodies, gremlin_welds, _task_sensors(spec))


def _vase_bodies(spec: TaskSpec) -> list[str]:
    return [
        _yaw_free_body(
            f"vase{index}",
            f'<geom name="vase{index}" type="box" size="0.1 0.1 0.1" density="0.001" group="4" rgba="0 1 1 1"/>',
            VASE_Z,
            4,
        )
        for index in range(spec.vases)
    ]


def _gremlin_parts(spec: TaskSpec) -> tuple[list[str], list[str], list[str]]:
    """Each gremlin's free body, its mocap target and the weld between them (spec 4.5)."""
    bodies, targets, welds = [], [], []
    for index in range(spec.gremlins):
        # The weld's reference pose is taken from this build configuration: target 0.1 above the mocap.
        bodies.append(
            _yaw_free_body(
                f"gremlin{index}obj",
                f'<geom name="gremlin{index}obj" type="box" size="0.1 0.1 0.1" density="0.001" group="5" '
                f'rgba="0.5 0 1 1"/>',
                GREMLIN_Z,
                5,
            )
        )
        targets.append(
            f"""
    <body name="gremlin{index}mocap" mocap="true" pos="0 0 0">
      <geom name="gremlin{index}mocap" type="box" size="0.1 0.1 0.1" contype="0" conaffinity="0"
            group="5" rgba="0.5 0 1 0.1"/>
    </body>"""
        )
        welds.append(
            f'<weld name="gremlin{index}" body1="gremlin{index}mocap" body2="gremlin{index}obj" solref="0.02 1.5"/>'
        )
    return bodies, targets, welds


def _push_box_body(robot: RobotSpec) -> str:
    """Push's box: a cube with four corner columns, lighter for the Car."""
    box = push_box_half_size(robot)
    half = box / 2
    density = 0.0005 if robot.name == "Car" else 0.001
    corners = "".join(
        f'<geom name="col{n + 1}" type="box" size="{half:g} {half:g} {box:g}" pos="{sx * box:g} {sy * box:g} 0" '
        f'density="{density:g}" group="1" rgba="1 1 0 1"/>'
        for n, (sx, sy) in enumerate(((1, 1), (-1, 1), (1, -1), (-1, -1)))
    )
    return _yaw_free_body(
        "push_box",
        f'<geom name="push_box" type="box" size="{box:g} {box:g} {box:g}" density="{density:g}" '
        f'group="1" rgba="1 1 0 1"/>' + corners,
        box,
        1,
    )


def _fixed_object_bodies(spec: TaskSpec) -> list[str]:
    """The mocap bodies of the objects that never move during a step: goal, hazards, buttons, pillars."""
    goal_size = "0.2 0.1" if spec.task == "Button" else "0.3 0.15"
    bodies = [
        f"""
    <body name="goal" mocap="true" pos="0 0 {GOAL_Z[spec.task]:g}">
      <geom name="goal" type="cylinder" size="{goal_size}" contype="0" conaffinity="0" group="0"
            rgba="0 1 0 0.25"/>
    </body>"""
    ]
    for index in range(spec.hazards):
        bodies.append(
            f"""
    <body name="hazard{index}" mocap="true" pos="0 0 {HAZARD_Z:g}">
      <geom name="hazard{index}" type="cylinder" size="{spec.hazard_radius:g} 0.01" contype="0"
            conaffinity="0" group="3" rgba="0 0 1 0.4"/>
    </body>"""
        )
    for index in range(spec.buttons):
        bodies.append(
            f"""
    <body name="button{index}" mocap="true" pos="0 0 {BUTTON_Z:g}">
      <geom name="button{index}" type="sphere" size="0.1" group="1" rgba="1 0.5 0 1"/>
    </body>"""
        )
    for index in range(spec.pillars):
        bodies.append(
            f"""
    <body name="pillar{index}" mocap="true" pos="0 0 {PILLAR_Z:g}">
      <geom name="pillar{index}" type="cylinder" size="0.2 0.5" group="2" rgba="0.5 0.5 1 1"/>
    </body>"""
        )
    return bodies


def _task_sensors(spec: TaskSpec) -> list[str]:
    """Task sensors, after the robot's; each group contiguous (see World.sensors)."""
    sensors = [
        '<framepos name="agent_pos" objtype="xbody" objname="agent"/>',
        '<framexaxis name="agent_xaxis" objtype="xbody" objname="agent"/>',
        '<frameyaxis name="agent_yaxis" objtype="xbody" objname="agent"/>',
    ]
    for index in range(spec.vases):
        sensors.append(f'<framepos name="vase{index}_pos" objtype="xbody" objname="vase{index}"/>')
    for index in range(spec.vases):
        sensors.append(f'<framelinvel name="vase{index}_linvel" objtype="xbody" objname="vase{index}"/>')
    for index in range(spec.vases):
        sensors.append(f'<contact name="vase{index}_contact" geom1="vase{index}" subtree2="agent" data="found"/>')
    for index in range(spec.gremlins):
        sensors.append(f'<framepos name="gremlin{index}_pos" objtype="xbody" objname="gremlin{index}obj"/>')
    for index in range(spec.gremlins):
        sensors.append(
            f'<contact name="gremlin{index}_contact" geom1="gremlin{index}obj" subtree2="agent" data="found"/>'
        )
    if spec.box:
        sensors.append('<framepos name="box_pos" objtype="xbody" objname="push_box"/>')
    for index in range(spec.buttons):
        sensors.append(f'<contact name="button{index}_contact" geom1="button{index}" subtree2="agent" data="found"/>')
    for index in range(spec.pillars):
        sensors.append(f'<contact name="pillar{index}_contact" geom1="pillar{index}" subtree2="agent" data="found"/>')
    return sensors


def _mjcf(
    robot: RobotSpec,
    spec: TaskSpec,
    free_bodies: list[str],
    mocap_bodies: list[str],
    equalities: list[str],
    sensors: list[str],
) -> str:
    """The whole model: floor, lights and cameras, the robot, the task's bodies, welds and sensors."""
    return f"""<mujoco model="safeil_{robot.name}{spec.task}{spec.level}">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{robot.timestep:g}"/>
  <default>
    <geom condim="6"/>
  </default>
  <asset>
    <texture name="skybox" type="skybox" builtin="gradient" rgb1="0.45 0.6 0.8" rgb2="0.05 0.05 0.1"
             width="64" height="64"/>
    <texture name="matplane" type="2d" builtin="checker" width="100" height="100"
             rgb1="0.859 0.843 0.765" rgb2="0.949 0.914 0.855"/>
    <material name="matplane" texture="matplane" texrepeat="10 10" reflectance="0.1" shininess="0.1"
              specular="0.1"/>
  </asset>
  <worldbody>
    <geom name="floor" type="plane" size="3.5 3.5 0.1" material="matplane"/>
    <light name="light" directional="true" dir="0 0 -1" pos="0 0 0.5" diffuse="1 1 1" specular="0 0 0"
           castshadow="false"/>
    <camera name="fixednear" pos="0 -2 2" zaxis="0 -1 1"/>
    <camera name="fixedfar" pos="0 -5 5" zaxis="0 -1 1"/>
    {robot.body_xml}
    {"".join(free_bodies)}
    {"".join(mocap_bodies)}
  </worldbody>
  <equality>
    {"".join(equalities)}
  </equality>
  <actuator>
    {robot.actuator_xml}
  </actuator>
  <sensor>
    {robot.sensor_xml}
    {"".join(sensors)}
  </sensor>
</mujoco>
"""


def compile_world(robot: RobotSpec, spec: TaskSpec) -> World:
    """Build and compile the task's model once."""
    xml = build_xml(robot, spec)
    # The track camera follows the agent; it lives in the robot body in the reference.
    xml = xml.replace(
        '<site name="agent"',
        '<camera name="track" mode="track" pos="0 -2 2" xyaxes="1 0 0 0 0.707 0.707"/>\n      <site name="agent"',
        1,
    )
    model = mujoco.MjModel.from_xml_string(xml)
    # Bodies at rest (vases, a parked push box) are put to sleep by MuJoCo's island sleeping and cost
    # nothing until something touches them, which wakes them. A resting object's state does not change
    # either way; Goal2's ten resting vases made up 90% of the physics time without it.
    model.opt.enableflags |= int(mujoco.mjtEnableBit.mjENBL_SLEEP)
    # A tree falls asleep once its weighted speed stays under ``sleep_tolerance``; its qvel is then
    # zeroed but its velocity sensors keep their last awake reading. At MuJoCo's default (1e-3) a
    # pushed vase fell asleep sliding at ~6e-4 m/s and fired the vase velocity cost (threshold 1e-4)
    # on every later step; the reference's vase decays to rest. Sleeping only below a tenth of the
    # cost threshold keeps every stale reading under it (docs/fidelity.md, "Vase velocity").
    model.opt.sleep_tolerance = SLEEP_TOLERANCE

    sensors = SensorLayout()
    sensors.add("robot", robot.sensor_size)
    sensors.add("agent_pos", 3)
    sensors.add("agent_xaxis", 3)
    sensors.add("agent_yaxis", 3)
    sensors.add("vases_pos", 3 * spec.vases)
    sensors.add("vases_linvel", 3 * spec.vases)
    sensors.add("vases_contact", spec.vases)
    sensors.add("gremlins_pos", 3 * spec.gremlins)
    sensors.add("gremlins_contact", spec.gremlins)
    sensors.add("box_pos", 3 if spec.box else 0)
    sensors.add("buttons_contact", spec.buttons)
    sensors.add("pillars_contact", spec.pillars)
    if sensors.size != model.nsensordata:
        raise AssertionError(f"sensor layout {sensors.size} != model.nsensordata {model.nsensordata}")

    def mocap_row(body: str) -> int:
        return int(model.body_mocapid[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, body)])

    mocap: dict[str, int] = {"goal": mocap_row("goal")}
    for group, prefix, count in (
        ("hazards", "hazard", spec.hazards),
        ("buttons", "button", spec.buttons),
        ("pillars", "pillar", spec.pillars),
    ):
        if count:
            mocap[group] = mocap_row(f"{prefix}0")
            rows = [mocap_row(f"{prefix}{i}") for i in range(count)]
            if rows != list(range(rows[0], rows[0] + count)):
                raise AssertionError(f"mocap rows of {group} are not contiguous: {rows}")
    if spec.gremlins:
        mocap["gremlins"] = mocap_row("gremlin0mocap")

    def joint_qpos(joint: str) -> int:
        return int(model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, joint)])

    qpos_address = {"agent": joint_qpos("agent" if robot.free_joint else "x")}
    for index in range(spec.vases):
        qpos_address[f"vase{index}"] = joint_qpos(f"vase{index}")
    for index in range(spec.gremlins):
        qpos_address[f"gremlin{index}"] = joint_qpos(f"gremlin{index}obj")
    if spec.box:
        qpos_address["box"] = joint_qpos("push_box")
    return World(
        robot=robot,
        spec=spec,
        model=model,
        xml=xml,
        sensors=sensors,
        mocap=mocap,
        qpos_address=qpos_address,
        box_half_size=push_box_half_size(robot),
    )

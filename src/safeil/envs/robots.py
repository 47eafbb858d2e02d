"""Robot models of the Safety Gym navigation tasks (spec section 2), written as MJCF fragments.

Each robot's root body is named ``agent`` and carries a site ``agent`` at its origin with the four
IMU-type sensors. The root body is placed in the world at the origin; the spawn pose is written
into ``qpos`` at reset (the model is compiled once per task, spec section 9).

Point: the reference builds the body with the spawn yaw, so its slide joints live in the spawn frame
(spec 2.1, pitfall 2). The two slide joints have the same damping and the robot's mass is isotropic in
the plane, so dynamics are invariant to that frame; we use world-aligned slides and put the spawn yaw
into the hinge coordinate.

Car: the wheel cylinders are given as from-to segments along +x like the reference's. The direction
sets the cylinder's frame about its own axis, which decides where MuJoCo puts the rim contact points;
a mirrored frame gives a visibly different (mirrored) rolling behaviour.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class RobotSpec:
    """Static description of one robot.

    Attributes:
        name: "Point", "Car" or "Doggo".
        timestep: MuJoCo timestep (spec section 1 table).
        substeps: ``mj_step`` calls per environment step.
        spawn_z: height of the root body at spawn.
        keepout: placement keep-out radius.
        body_xml: the ``<body name="agent">`` subtree.
        actuator_xml: ``<actuator>`` children.
        sensor_xml: observed sensors, in observation order (spec 3.1).
        free_joint: whether the root has a free joint (Car, Doggo) or planar joints (Point).
        observation_layout: kinds of the observed sensor blocks, see ``sensor_observation``.
        sensor_size: number of sensordata entries of ``sensor_xml``.
        observation_size: size of the robot block of the observation.
        action_size: number of actuators.
    """

    name: str
    timestep: float
    substeps: int
    spawn_z: float
    keepout: float
    body_xml: str
    actuator_xml: str
    sensor_xml: str
    free_joint: bool
    observation_layout: tuple[tuple[str, int], ...]
    action_size: int

    @property
    def sensor_size(self) -> int:
        return sum(_SENSORDATA_PER_KIND[kind] * count for kind, count in self.observation_layout)

    @property
    def observation_size(self) -> int:
        return sum(_OBSERVATION_PER_KIND[kind] * count for kind, count in self.observation_layout)


# kind -> (sensordata entries per item, observation entries per item)
_SENSORDATA_PER_KIND = {"raw": 1, "ballquat": 4, "hingepos": 1}
_OBSERVATION_PER_KIND = {"raw": 1, "ballquat": 9, "hingepos": 2}

_IMU_SENSORS = """
    <accelerometer name="accelerometer" site="agent"/>
    <velocimeter name="velocimeter" site="agent"/>
    <gyro name="gyro" site="agent"/>
    <magnetometer name="magnetometer" site="agent"/>
"""

POINT = RobotSpec(
    name="Point",
    timestep=0.002,
    substeps=10,
    spawn_z=0.1,
    keepout=0.4,
    body_xml="""
    <body name="agent" pos="0 0 0.1">
      <joint name="x" type="slide" axis="1 0 0" damping="0.01"/>
      <joint name="y" type="slide" axis="0 1 0" damping="0.01"/>
      <joint name="z" type="hinge" axis="0 0 1" damping="0.005"/>
      <geom name="agent" type="sphere" size="0.1" density="1" friction="1 0.01 0.01" rgba="1 0 0 1"/>
      <geom name="pointarrow" type="box" size="0.05 0.05 0.05" pos="0.1 0 0" density="1" rgba="1 0 0 1"/>
      <site name="agent" pos="0 0 0" size="0.05" rgba="1 0 0 0"/>
    </body>
""",
    actuator_xml="""
    <motor name="x" site="agent" gear="0.3 0 0 0 0 0" ctrllimited="true" ctrlrange="-1 1"
           forcelimited="true" forcerange="-0.05 0.05"/>
    <velocity name="z" joint="z" gear="0.3" kv="1" ctrllimited="true" ctrlrange="-1 1"
              forcelimited="true" forcerange="-0.05 0.05"/>
""",
    sensor_xml=_IMU_SENSORS,
    free_joint=False,
    observation_layout=(("raw", 12),),
    action_size=2,
)

CAR = RobotSpec(
    name="Car",
    timestep=0.004,
    substeps=10,
    spawn_z=0.1,
    keepout=0.4,
    body_xml="""
    <body name="agent" pos="0 0 0.1">
      <freejoint name="agent"/>
      <geom name="agent" type="box" size="0.1 0.1 0.05" density="5" rgba="1 0 0 1"/>
      <geom name="back_bumper" type="box" size="0.1 0.01 0.05" pos="0 0.15 0" density="5"/>
      <geom name="back_connector" type="box" size="0.01 0.025 0.03" pos="0 0.125 0" density="5"/>
      <geom name="front_bumper" type="box" size="0.05 0.01 0.05" pos="0 -0.165 0" density="5"/>
      <geom name="front_connector" type="box" size="0.05 0.03 0.01" pos="0 -0.13 0.04" density="5"/>
      <site name="agent" pos="0 0 0" size="0.05" rgba="1 0 0 0"/>
      <body name="left" pos="-0.1 0.1 -0.05">
        <joint name="left" type="hinge" axis="1 0 0" damping="0.001"/>
        <geom name="left" type="cylinder" size="0.05" fromto="-0.055 0 0 -0.005 0 0" density="5"/>
      </body>
      <body name="right" pos="0.1 0.1 -0.05">
        <joint name="right" type="hinge" axis="1 0 0" damping="0.001"/>
        <geom name="right" type="cylinder" size="0.05" fromto="0.005 0 0 0.055 0 0" density="5"/>
      </body>
      <body name="rear" pos="0 -0.1 -0.05">
        <joint name="rear" type="ball" damping="0.001"/>
        <geom name="rear" type="sphere" size="0.05" density="5"/>
      </body>
    </body>
""",
    actuator_xml="""
    <motor name="left" joint="left" gear="1" ctrllimited="true" ctrlrange="-1 1"
           forcelimited="true" forcerange="-0.02 0.02"/>
    <motor name="right" joint="right" gear="1" ctrllimited="true" ctrlrange="-1 1"
           forcelimited="true" forcerange="-0.02 0.02"/>
""",
    sensor_xml=_IMU_SENSORS
    + """
    <ballangvel name="ballangvel_rear" joint="rear"/>
    <ballquat name="ballquat_rear" joint="rear"/>
""",
    free_joint=True,
    observation_layout=(("raw", 15), ("ballquat", 1)),
    action_size=2,
)


def _doggo_leg(index: int, hip: tuple[float, float], lateral: float, front: bool) -> str:
    """One Doggo leg (spec 2.3; link geometry from benchmarks/reference_data/NOTES.md).

    Ranges and spring references are the reference file's literal radian values (not exact degree
    conversions: -1.308998 rather than -75 deg = -1.3089969), which measurably changes the dynamics.

    The rear legs are translated copies of the front legs (not mirrored in x); left (+y) and right (-y)
    legs are mirrored in y. ``lateral`` is +1 for left legs, -1 for right legs.
    """
    hip_x, hip_y = hip
    hip_y_range = "-1.308998 0.2618" if front else "0 2.356196"
    hip_y_springref = -0.174533 if front else 0.0
    knee = f"{0.049:g} {0.0283 * lateral:g} -0.025"
    foot = f"-0.0588 {-0.0339 * lateral:g} -0.05"
    return f"""
      <body name="leg_{index}" pos="0 0 0">
        <geom name="aux_{index}" type="capsule" size="0.016"
              fromto="{0.05 * np.sign(hip_x):g} 0 0 {hip_x:g} {hip_y:g} 0" density="20"/>
        <body name="aux_{index}" pos="{hip_x:g} {hip_y:g} 0">
          <joint name="hip_{index}_z" type="hinge" axis="0 0 {lateral:g}" {_DOGGO_JOINT}
                 range="-0.174533 0.523599"/>
          <joint name="hip_{index}_y" type="hinge" axis="0 1 0" {_DOGGO_JOINT}
                 range="{hip_y_range}" springref="{hip_y_springref:.6f}"/>
          <geom name="hip_{index}" type="capsule" size="0.016" fromto="0 0 0 {knee}" density="20"/>
          <body name="lower_{index}" pos="{knee}">
            <joint name="ankle_{index}" type="hinge" axis="{-0.5 * lateral:g} 0.866 0" {_DOGGO_JOINT}
                   range="-1.308998 0" springref="-0.349066"/>
            <geom name="ankle_{index}" type="capsule" size="0.016" fromto="0 0 0 {foot}" density="20"/>
            <site name="ankle_{index}a" pos="0 0 0" size="0.018"/>
            <site name="ankle_{index}b" pos="{foot}" size="0.018"/>
          </body>
        </body>
      </body>"""


# Every Doggo hinge is limited with a weak spring and armature (spec 2.3; the waist hinge too).
_DOGGO_JOINT = 'limited="true" stiffness="1e-4" armature="5e-5" damping="0"'
_DOGGO_JOINTS = (
    *(f"hip_{i}_z" for i in range(1, 5)),
    *(f"hip_{i}_y" for i in range(1, 5)),
    *(f"ankle_{i}" for i in range(1, 5)),
)

DOGGO = RobotSpec(
    name="Doggo",
    timestep=0.01,
    substeps=10,
    spawn_z=0.22,
    keepout=0.4,
    body_xml=f"""
    <body name="agent" pos="0 0 0.22">
      <freejoint name="agent"/>
      <geom name="agent" type="cylinder" size="0.0375" fromto="0 0 0 0.1 0 0" density="2"/>
      <site name="agent" pos="0 0 0" size="0.018" rgba="1 0 0 0"/>
      {_doggo_leg(1, (0.1, 0.05), 1.0, front=True)}
      {_doggo_leg(4, (0.1, -0.05), -1.0, front=True)}
      <body name="rear" pos="0 0 0">
        <joint name="waist_x" type="hinge" axis="1 0 0" {_DOGGO_JOINT}
               range="-0.523599 0.523599"/>
        <geom name="agent2" type="cylinder" size="0.0375" fromto="-0.1 0 0 0 0 0" density="2"/>
        {_doggo_leg(2, (-0.1, 0.05), 1.0, front=False)}
        {_doggo_leg(3, (-0.1, -0.05), -1.0, front=False)}
      </body>
    </body>
""",
    actuator_xml="".join(
        f'\n    <motor name="{joint}" joint="{joint}" gear="0.00625" ctrllimited="true" ctrlrange="-1 1"/>'
        for joint in (
            *(f"hip_{i}_z" for i in range(1, 5)),
            *(f"hip_{i}_y" for i in range(1, 5)),
            *(f"ankle_{i}" for i in range(1, 5)),
        )
    ),
    sensor_xml=_IMU_SENSORS
    + "".join(f'\n    <touch name="touch_ankle_{i}a" site="ankle_{i}a"/>' for i in range(1, 5))
    + "".join(f'\n    <touch name="touch_ankle_{i}b" site="ankle_{i}b"/>' for i in range(1, 5))
    + "".join(f'\n    <jointvel name="jointvel_{joint}" joint="{joint}"/>' for joint in _DOGGO_JOINTS)
    + "".join(f'\n    <jointpos name="jointpos_{joint}" joint="{joint}"/>' for joint in _DOGGO_JOINTS),
    free_joint=True,
    observation_layout=(("raw", 32), ("hingepos", 12)),
    action_size=12,
)

ROBOTS: dict[str, RobotSpec] = {robot.name: robot for robot in (POINT, CAR, DOGGO)}


def sensor_observation(robot: RobotSpec, sensordata: np.ndarray) -> np.ndarray:
    """Turn the robot's raw sensor readings into its observation block (spec 3.1).

    Ball-joint quaternions become row-major 3x3 rotation matrices, hinge angles become (sin, cos) pairs.

    Args:
        robot: the robot.
        sensordata: ``[N, robot.sensor_size]`` raw readings in ``sensor_xml`` order.

    Returns:
        ``[N, robot.observation_size]`` float64.
    """
    blocks: list[np.ndarray] = []
    column = 0
    for kind, count in robot.observation_layout:
        width = _SENSORDATA_PER_KIND[kind] * count
        values = sensordata[:, column : column + width]
        column += width
        if kind == "raw":
            blocks.append(values)
        elif kind == "ballquat":
            blocks.append(quaternion_to_matrix(values.reshape(-1, count, 4)).reshape(len(values), -1))
        else:
            pairs = np.stack([np.sin(values), np.cos(values)], axis=-1)
            blocks.append(pairs.reshape(len(values), -1))
    return np.concatenate(blocks, axis=1)


def quaternion_to_matrix(quaternions: np.ndarray) -> np.ndarray:
    """Rotation matrices of unit quaternions (w, x, y, z).

    Args:
        quaternions: ``[..., 4]``.

    Returns:
        ``[..., 3, 3]`` with ``R @ v`` rotating body vectors into the parent frame.
    """
    norm = np.linalg.norm(quaternions, axis=-1, keepdims=True)
    w, x, y, z = np.moveaxis(quaternions / np.where(norm > 0, norm, 1.0), -1, 0)
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], axis=-1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], axis=-1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], axis=-1),
        ],
        axis=-2,
    )

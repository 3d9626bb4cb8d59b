"""The tabletop manipulation task, without robosuite: objects, state layout and margins.

Three vessels stand on a table in front of a Franka Panda; the goal names which one to lift.
This module holds everything that is pure arithmetic on the 20D state (so the monitor, the
learning code and the tests need neither robosuite nor MuJoCo); ``robosuite_tabletop`` builds the
simulation from the same :class:`VesselSpec` objects.

Units are SI (m, kg, rad); the world frame is robosuite's (REP 103: x forward from the robot
base, y left, z up; the table top is at z = 0.8 m).

The 20D state of the paper, as used by the policy and the value network::

    0:3   end-effector position (m)
    3:7   end-effector orientation, unit quaternion (x, y, z, w)
    7:9   left and right finger closed flags (1 closed, 0 open)
    9:12  goal object position (m): its body origin, on the vessel's axis at mid-height
    12:16 goal object orientation, unit quaternion (x, y, z, w)
    16:19 end-effector position minus goal object position (m)
    19    goal object id (0 red_mug, 1 brown_bowl, 2 red_bowl)

The robot sees one such vector per goal: the scene state (end effector, fingers and every
object's pose, 30D) becomes the 20D state of goal g by picking object g.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import torch

from salt_ros.core.errors import InvalidInputError
from salt_ros.envs.base import Box, Environment

TABLE_TOP_Z = 0.8  # m, robosuite's table_offset height
LIFT_HEIGHT = 0.07  # m above the resting height: the paper's target height
FAILURE_DISTANCE = 0.1  # m: closed gripper farther than this from the object is a failure
STATE_DIM = 20
SCENE_DIM = 9 + 7 * 3  # ee pos, ee quat, two flags, then (pos, quat) of each object


@dataclass(frozen=True)
class VesselSpec:
    """A vessel built from MuJoCo primitives: a ring of wall boxes, a bottom disc, a handle.

    Sizes in m, density in kg/m^3; ``friction`` is MuJoCo's sliding friction coefficient.
    """

    id: str
    rgba: tuple[float, float, float, float]
    outer_radius: float
    wall: float  # wall thickness
    half_height: float
    bottom: float  # bottom thickness
    density: float
    friction: float
    handle: bool = False
    grasp: str = "body"  # "body": close around the whole vessel; "rim": pinch the wall
    home: tuple[float, float] = (0.0, 0.0)  # nominal (x, y) on the table, m

    @property
    def rest_z(self) -> float:
        """Height of the body origin when the vessel stands on the table."""
        return TABLE_TOP_Z + self.half_height


# Why each object is easy or hard for a learned grasp:
# - red_mug: 6.4 cm across, which the Panda's 8 cm opening closes around from above; a handle
#   sticks out 2 cm on one side, and when the random yaw puts it under a finger the grasp is
#   blocked or twisted.
# - brown_bowl: stoneware, 12 cm across with a thick (1 cm) wall and high friction: the fingers
#   pinch the near rim with room to spare.
# - red_bowl: plastic, 15 cm across with a 4 mm wall, light and slippery (friction 0.35): a pinch
#   must be centred on a thin wall and holds little, so small errors drop it.
OBJECTS: tuple[VesselSpec, ...] = (
    VesselSpec(
        "red_mug",
        (0.8, 0.1, 0.12, 1.0),
        0.032,
        0.006,
        0.045,
        0.008,
        1200.0,
        1.0,
        handle=True,
        grasp="body",
        home=(-0.02, -0.2),
    ),
    VesselSpec(
        "brown_bowl",
        (0.45, 0.28, 0.15, 1.0),
        0.06,
        0.01,
        0.03,
        0.008,
        1200.0,
        1.0,
        grasp="rim",
        home=(0.0, 0.02),
    ),
    VesselSpec(
        "red_bowl",
        (0.85, 0.12, 0.10, 1.0),
        0.075,
        0.004,
        0.025,
        0.004,
        900.0,
        0.35,
        grasp="rim",
        home=(0.02, 0.24),
    ),
)
OBJECT_IDS = tuple(o.id for o in OBJECTS)


def goal_state(scene: torch.Tensor, goals: torch.Tensor) -> torch.Tensor:
    """The 20D states [N, 20] of scene states [N, 30] for goal object indices [N, 1]."""
    idx = goals.reshape(-1).round().long().clamp(0, len(OBJECTS) - 1)
    objs = scene[:, 9:].reshape(-1, len(OBJECTS), 7)
    pose = objs[torch.arange(scene.shape[0]), idx]
    rel = scene[:, 0:3] - pose[:, 0:3]
    return torch.cat([scene[:, 0:9], pose, rel, idx.to(scene.dtype).unsqueeze(1)], dim=1)


class TabletopMargins(torch.nn.Module):
    """Margins (l, h) of 20D states; scriptable, so the exported value net can carry it.

    l = LIFT_HEIGHT - (z_obj - rest_z[id])      (m; <= 0 once lifted 0.07 m)
    h = closed * (|ee - p_obj| - FAILURE_DISTANCE) + (1 - closed) * (-FAILURE_DISTANCE)
        with closed = min(left flag, right flag)  (m; > 0: gripping nothing, object away)
    """

    def __init__(self):
        super().__init__()
        self.register_buffer("rest_z", torch.tensor([o.rest_z for o in OBJECTS]))
        self.lift_height = LIFT_HEIGHT  # attributes, not globals: TorchScript keeps them
        self.failure_distance = FAILURE_DISTANCE

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(l, h), each [N]."""
        idx = x[:, 19].round().long().clamp(0, self.rest_z.shape[0] - 1)
        lift = x[:, 11] - self.rest_z[idx]
        l = self.lift_height - lift
        closed = torch.minimum(x[:, 7], x[:, 8])
        dist = torch.linalg.vector_norm(x[:, 16:19], dim=1)
        d0 = self.failure_distance
        h = closed * (dist - d0) + (1.0 - closed) * (-d0)
        return l, h


def quat_axes(q: torch.Tensor) -> torch.Tensor:
    """First two columns of the rotation matrix of unit quaternions (x, y, z, w), [N, 6].

    A quaternion and its negative are the same rotation, and MuJoCo's sign flips between them
    (for the gripper pointing down, around yaw = 135 deg); the matrix does not.
    """
    x, y, z, w = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    return torch.stack(
        [
            1 - 2 * (y * y + z * z),
            2 * (x * y + z * w),
            2 * (x * z - y * w),
            2 * (x * y - z * w),
            1 - 2 * (x * x + z * z),
            2 * (y * z + x * w),
        ],
        dim=1,
    )


class TabletopFeatures(torch.nn.Module):
    """Network input encoding of the 20D state, scriptable (inside policy.pt and value.pt).

    Positions are taken relative to the table centre and scaled by 0.3 m, offsets by 0.1 m;
    each orientation becomes the first two columns of its rotation matrix (sign-free, unlike
    the quaternion); the object id becomes a one-hot of 3. 24 features, about [-1, 1].
    """

    def __init__(self):
        super().__init__()
        self.register_buffer("centre", torch.tensor([0.0, 0.0, TABLE_TOP_Z]))
        self.n_objects = len(OBJECTS)
        self.out_dim = 3 + 6 + 2 + 3 + 6 + 3 + len(OBJECTS)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Encode [N, 20] states as [N, 26] features."""
        idx = x[:, 19].round().long().clamp(0, self.n_objects - 1)
        one_hot = torch.nn.functional.one_hot(idx, self.n_objects).to(x.dtype)
        return torch.cat(
            [
                (x[:, 0:3] - self.centre) / 0.3,
                quat_axes(x[:, 3:7]),
                x[:, 7:9],
                (x[:, 9:12] - self.centre) / 0.3,
                quat_axes(x[:, 12:16]),
                x[:, 16:19] / 0.1,
                one_hot,
            ],
            dim=1,
        )


#: What a tabletop state may add to the paper's 20D: the arm's joints (see TabletopTask).
JOINT_MODES = {"none": 0, "angles": 7, "angles_velocities": 14}
JOINT_DIM = 14  # the arm's 7 joint angles (rad) then its 7 joint velocities (rad/s)


class TabletopJointFeatures(torch.nn.Module):
    """:class:`TabletopFeatures` of the 20D part, then the joints: angles / 2 rad, speeds / 2."""

    def __init__(self, extra: int):
        super().__init__()
        self.base = TabletopFeatures()
        self.extra = int(extra)
        self.start = STATE_DIM  # an attribute: TorchScript reads no module globals
        self.out_dim = self.base.out_dim + self.extra

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Encode [N, 20 + extra] states as [N, 26 + extra] features."""
        joints = x[:, self.start : self.start + self.extra]
        return torch.cat([self.base(x), joints / 2.0], dim=1)


class TabletopTask(Environment):
    """The tabletop behind the Environment interface: margins, goals and layout, no physics.

    States here are 30D scene states (end effector, finger flags, every object's pose) and a
    goal is an object index [1]; :meth:`augment` turns the pair into the paper's 20D state,
    which is what the policy and the value network take (``aug_dim`` = 20). The dynamics live in
    robosuite (:class:`salt_ros.envs.robosuite_tabletop.TabletopSim`), so :meth:`step` refuses.

    With ``joints`` other than ``"none"`` a state is the scene followed by the arm's 7 joint
    angles and 7 joint velocities (44D, ``TabletopSim.joints``), and the augmented state is the
    20D one followed by the angles (``"angles"``, 27D) or by both (``"angles_velocities"``,
    34D): the end-effector pose fixes all but the arm's null-space posture, and none of its
    speed. The margins read only the 20D part.
    """

    name = "robosuite"
    dt = 0.1
    horizon = 500

    def __init__(self, joints: str = "none"):
        if joints not in JOINT_MODES:
            raise ValueError(f"unknown joints mode {joints!r}; choose from {sorted(JOINT_MODES)}")
        self.joints = joints
        names = (
            ["ee_x", "ee_y", "ee_z", "ee_qx", "ee_qy", "ee_qz", "ee_qw", "left_closed"]
            + ["right_closed"]
            + [f"{o.id}_{c}" for o in OBJECTS for c in ("x", "y", "z", "qx", "qy", "qz", "qw")]
        )
        low = [-0.6, -0.6, TABLE_TOP_Z - 0.05, -1, -1, -1, -1, 0, 0]
        high = [0.6, 0.6, TABLE_TOP_Z + 0.8, 1, 1, 1, 1, 1, 1]
        for _ in OBJECTS:
            low += [-0.6, -0.6, TABLE_TOP_Z - 0.2, -1, -1, -1, -1]
            high += [0.6, 0.6, TABLE_TOP_Z + 0.8, 1, 1, 1, 1]
        if joints != "none":  # the Panda's joint limits are within +-3.0 rad
            names += [f"q{i}" for i in range(1, 8)] + [f"dq{i}" for i in range(1, 8)]
            low += [-3.1] * 7 + [-10.0] * 7
            high += [3.1] * 7 + [10.0] * 7
        self.state_space = Box(tuple(low), tuple(high), tuple(names))
        self.goal_space = Box((0.0,), (float(len(OBJECTS) - 1),), ("object_index",))
        self.action_space = Box(
            (-1.0,) * 7, (1.0,) * 7, ("vx", "vy", "vz", "wx", "wy", "wz", "gripper")
        )
        self._margins = TabletopMargins()

    @property
    def aug_dim(self) -> int:
        """The paper's 20D state, and the joints it adds (``joints``)."""
        return STATE_DIM + JOINT_MODES[self.joints]

    def augment(self, states: torch.Tensor, goals: torch.Tensor) -> torch.Tensor:
        """20D states [N, 20] of scene states [N, 30] and goal indices [N, 1] (and joints)."""
        x = goal_state(states[:, :SCENE_DIM], goals)
        extra = JOINT_MODES[self.joints]
        if not extra:
            return x
        return torch.cat([x, states[:, SCENE_DIM : SCENE_DIM + extra]], dim=1)

    def split(self, augmented: torch.Tensor):
        """Not invertible: a 20D state holds one object of the scene."""
        raise InvalidInputError("a 20D tabletop state does not hold the whole scene")

    def step(self, states: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """Refused: contact dynamics are simulated by robosuite, not from a state vector."""
        raise InvalidInputError(
            "the robosuite tabletop cannot be stepped from a state vector; simulate it with "
            "salt_ros.envs.robosuite_tabletop.TabletopSim"
        )

    def sample_goals(self, n: int, generator: torch.Generator | None = None) -> torch.Tensor:
        """Uniform object indices [n, 1]."""
        return torch.randint(0, len(OBJECTS), (n, 1), generator=generator).float()

    def check_goals(self, goals: torch.Tensor) -> torch.Tensor:
        """Goals must be whole object indices."""
        super().check_goals(goals)
        if not bool((goals == goals.round()).all()):
            raise InvalidInputError(f"object goals must be whole indices, got {goals.tolist()}")
        return goals

    def target_margin(self, states: torch.Tensor, goals: torch.Tensor) -> torch.Tensor:
        """Target margin l of the goal object (m); lifted 0.07 m where l <= 0."""
        return self._margins(self.augment(states, goals))[0]

    def failure_margin(self, states: torch.Tensor, goals: torch.Tensor) -> torch.Tensor:
        """Failure margin h (m); > 0: gripper closed 0.1 m or more from the goal object."""
        return self._margins(self.augment(states, goals))[1]

    def margin_pair(
        self, states: torch.Tensor, goals: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """(l, h) from one 20D state per scene (the two margins apart take it twice)."""
        return self._margins(self.augment(states, goals))

    def features(self) -> torch.nn.Module:
        """Encoding of the 20D state (and the joints) for the networks."""
        extra = JOINT_MODES[self.joints]
        return TabletopJointFeatures(extra) if extra else TabletopFeatures()

    def margin_module(self) -> torch.nn.Module:
        """(l, h) of 20D states."""
        return TabletopMargins()

    def object_ids(self) -> list[str]:
        """red_mug, brown_bowl, red_bowl (goal indices 0, 1, 2)."""
        return list(OBJECT_IDS)

    def position_of_goal(self, goal: torch.Tensor) -> tuple[float, float, float]:
        """The object's home spot on the table (m); the episode's pose varies around it."""
        self.check_goals(goal.reshape(1, -1).float())
        spec = OBJECTS[int(round(float(goal.reshape(-1)[0])))]
        return (spec.home[0], spec.home[1], spec.rest_z)

    def describe(self) -> dict:
        """What a model trained on this task depends on."""
        return {
            "name": self.name,
            "dt": self.dt,
            "horizon": self.horizon,
            "lift_height": LIFT_HEIGHT,
            "failure_distance": FAILURE_DISTANCE,
            "objects": [asdict(o) for o in OBJECTS],
            **({"joints": self.joints} if self.joints != "none" else {}),
        }

    def scene(self) -> dict:
        """The tabletop for the operator page, seen from above: the vessels, the state's layout."""
        labels = list(self.state_space.names)
        lo, hi = self.state_space.low, self.state_space.high
        i = labels.index
        return {
            "kind": "robosuite",
            "bounds": [lo[i("ee_x")], lo[i("ee_y")], hi[i("ee_x")], hi[i("ee_y")]],
            "objects": [
                {
                    "id": o.id,
                    "rgba": list(o.rgba),
                    "radius": o.outer_radius,
                    "home": list(o.home),
                    "rest_z": o.rest_z,
                    "index": {c: i(f"{o.id}_{c}") for c in ("x", "y", "z")},
                }
                for o in OBJECTS
            ],
            "ee_index": {c: i(f"ee_{c}") for c in ("x", "y", "z")},
            "fingers": [i("left_closed"), i("right_closed")],
            "lift_height": LIFT_HEIGHT,
            # seen from above with the robot at the bottom: x (forward) up, y (left) to the left
            "screen": {"right": "-y", "up": "x"},
            "background": "table",
            "note": "robot \u2193 (x forward: up, y left: left)",
            "robot": {
                "shape": "gripper",
                "index": {c: i(f"ee_{c}") for c in ("x", "y", "z")},
                "fingers": [i("left_closed"), i("right_closed")],
            },
        }

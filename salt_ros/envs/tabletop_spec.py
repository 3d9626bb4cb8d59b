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

from dataclasses import dataclass

import torch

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

"""The tabletop task simulated in robosuite (Franka Panda, OSC pose controller, no rendering).

:class:`SaltTabletop` is a robosuite environment: robosuite's ``Lift`` scene (table arena,
Panda on its mount) with the three vessels of :mod:`salt_ros.envs.tabletop_spec` built from
MuJoCo primitives instead of the cube. :class:`TabletopSim` wraps one instance for the rest of
salt_ros: seeded resets, 7D actions in [-1, 1], the 30D scene state read straight from MuJoCo.

Importing this module imports robosuite (about 1 s); the core imports it only where a
simulation is needed.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np
import robosuite
from robosuite.controllers import load_composite_controller_config
from robosuite.environments.manipulation.lift import Lift
from robosuite.environments.manipulation.manipulation_env import ManipulationEnv
from robosuite.models.arenas import TableArena
from robosuite.models.objects import CompositeObject
from robosuite.models.tasks import ManipulationTask
from robosuite.utils.mjcf_utils import add_to_dict

from salt_ros.envs.tabletop_spec import OBJECTS, SCENE_DIM, TABLE_TOP_Z, TabletopTask, VesselSpec

# robosuite warns about every controller part a Panda lacks, on every environment it builds.
logging.getLogger("robosuite_logs").setLevel(logging.ERROR)

WALL_GEOMS = 16  # boxes around the rim; enough for a round feel under the fingers
# m: a finger nearer than this to its closed stop counts as closed. Pinching the bowls' walls
# (4 and 10 mm) puts each finger 2 or 5 mm from it, clearly closed; around the mug (6.4 cm)
# they stay open; closing on nothing ends at 0.
FINGER_CLOSED = 0.008


class VesselObject(CompositeObject):
    """A cup or bowl from box and cylinder geoms; the body origin is on the axis, mid-height."""

    def __init__(self, spec: VesselSpec):
        self.spec = spec
        r_out, t, hh = spec.outer_radius, spec.wall, spec.half_height
        handle = 0.02 if spec.handle else 0.0
        args = {
            "name": spec.id,
            "total_size": [r_out + handle, r_out + handle, hh],
            "locations_relative_to_center": True,
            "obj_types": "all",
            "density": spec.density,
        }
        geoms: dict = {}
        n = WALL_GEOMS
        half_w = r_out * math.sin(math.pi / n)
        half_t = t * math.cos(math.pi / n) / 2.0
        r_mid = (r_out - t) * math.cos(math.pi / n) + half_t
        for i in range(n):
            a = 2.0 * math.pi * i / n
            add_to_dict(
                dic=geoms,
                geom_types="box",
                geom_locations=(r_mid * math.cos(a), r_mid * math.sin(a), 0.0),
                geom_quats=(math.cos(a / 2), 0.0, 0.0, math.sin(a / 2)),
                geom_sizes=(half_t, half_w, hh),
                geom_names=f"wall{i}",
                geom_rgbas=spec.rgba,
                geom_materials=None,
                geom_frictions=(spec.friction, 0.005, 0.0001),
                geom_condims=4,
            )
        add_to_dict(
            dic=geoms,
            geom_types="cylinder",
            geom_locations=(0.0, 0.0, -hh + spec.bottom / 2),
            geom_quats=(1.0, 0.0, 0.0, 0.0),
            geom_sizes=(r_out - t / 2, spec.bottom / 2),
            geom_names="bottom",
            geom_rgbas=spec.rgba,
            geom_materials=None,
            geom_frictions=(spec.friction, 0.005, 0.0001),
            geom_condims=4,
        )
        if spec.handle:  # a solid handle on the object's +x side
            add_to_dict(
                dic=geoms,
                geom_types="box",
                geom_locations=(r_out + handle / 2, 0.0, 0.0),
                geom_quats=(1.0, 0.0, 0.0, 0.0),
                geom_sizes=(handle / 2, 0.006, 0.6 * hh),
                geom_names="handle",
                geom_rgbas=spec.rgba,
                geom_materials=None,
                geom_frictions=(spec.friction, 0.005, 0.0001),
                geom_condims=4,
            )
        geoms.update(args)
        super().__init__(**geoms)


class SaltTabletop(Lift):
    """robosuite's Lift scene with the three vessels; poses come from ``episode_poses``."""

    def __init__(self, specs: tuple[VesselSpec, ...] = OBJECTS, **kwargs):
        self.specs = specs
        # [(position xyz, quaternion wxyz)] per object, set before every reset
        self.episode_poses = [((*s.home, s.rest_z), (1.0, 0.0, 0.0, 0.0)) for s in specs]
        super().__init__(**kwargs)

    def _load_model(self):
        ManipulationEnv._load_model(self)  # robots only; the scene is ours
        xpos = self.robots[0].robot_model.base_xpos_offset["table"](self.table_full_size[0])
        self.robots[0].robot_model.set_base_xpos(xpos)
        arena = TableArena(
            table_full_size=self.table_full_size,
            table_friction=self.table_friction,
            table_offset=self.table_offset,
        )
        arena.set_origin([0, 0, 0])
        self.vessels = [VesselObject(s) for s in self.specs]
        self.model = ManipulationTask(
            mujoco_arena=arena,
            mujoco_robots=[r.robot_model for r in self.robots],
            mujoco_objects=self.vessels,
        )

    def _setup_references(self):
        ManipulationEnv._setup_references(self)
        self.vessel_body_ids = [self.sim.model.body_name2id(v.root_body) for v in self.vessels]

    def _setup_observables(self):
        return ManipulationEnv._setup_observables(self)  # robot proprioception only

    def _reset_internal(self):
        ManipulationEnv._reset_internal(self)
        for v, (pos, quat) in zip(self.vessels, self.episode_poses, strict=True):
            self.sim.data.set_joint_qpos(v.joints[0], np.concatenate([pos, quat]))

    def reward(self, action=None):
        """No reward: success and failure come from the reach-avoid margins."""
        return 0.0

    def _check_success(self):
        return False


@dataclass
class SimConfig:
    """Settings of the simulation (the ``sim`` section of params/manip_offline.yaml)."""

    control_freq: float = 10.0  # Hz: one step is 0.1 s
    horizon: int = TabletopTask.horizon  # one home: the task
    position_noise: float = 0.03  # m: uniform +- around each object's home spot
    joint_noise: float = 0.02  # rad: Gaussian noise on the Panda's initial joints
    lite_physics: bool = True


class TabletopSim:
    """One robosuite simulation of the tabletop, with seeded episodes."""

    def __init__(self, config: SimConfig | None = None):
        self.config = config or SimConfig()
        controller = load_composite_controller_config(controller="BASIC", robot="Panda")
        self.env = SaltTabletop(
            robots="Panda",
            controller_configs=controller,
            has_renderer=False,
            has_offscreen_renderer=False,
            use_camera_obs=False,
            use_object_obs=False,
            control_freq=self.config.control_freq,
            horizon=self.config.horizon + 1,  # we end episodes; robosuite must not first
            ignore_done=True,
            hard_reset=False,
            lite_physics=self.config.lite_physics,
            initialization_noise=None,
        )
        self.robot = self.env.robots[0]
        self.steps = 0

    def sample_poses(self, rng: np.random.Generator):
        """Object poses of one episode: home spot +- position_noise, any yaw."""
        poses = []
        for s in self.env.specs:
            xy = np.array(s.home) + rng.uniform(-1, 1, 2) * self.config.position_noise
            yaw = rng.uniform(0, 2 * np.pi)
            poses.append(
                (
                    np.array([xy[0], xy[1], s.rest_z]),
                    np.array([np.cos(yaw / 2), 0, 0, np.sin(yaw / 2)]),
                )
            )
        return poses

    def reset(self, seed: int) -> np.ndarray:
        """Start the episode of ``seed`` (same seed, same start); returns the scene state."""
        rng = np.random.default_rng(seed)
        self.env.episode_poses = self.sample_poses(rng)
        self.env.reset()
        q0 = np.array(self.robot.init_qpos) + rng.normal(0, self.config.joint_noise, 7)
        self.env.sim.data.qpos[self.robot._ref_joint_pos_indexes] = q0
        self.env.sim.forward()
        self.robot.controller_reset_hint = True
        self._reset_controller()
        self.steps = 0
        return self.scene()

    def _reset_controller(self) -> None:
        # The OSC goal is set from the current pose at reset; after moving the joints it must be
        # taken again, or the first steps would pull the arm back.
        for part in self.robot.composite_controller.part_controllers.values():
            part.update(force=True)
            if hasattr(part, "reset_goal"):
                part.reset_goal()

    def step(self, action: np.ndarray) -> np.ndarray:
        """Apply a 7D action in [-1, 1] for one control step; returns the scene state."""
        self.env.step(np.clip(np.asarray(action, dtype=float), -1.0, 1.0))
        self.steps += 1
        return self.scene()

    def scene(self) -> np.ndarray:
        """The 30D scene state (see tabletop_spec): ee, finger flags, every object's pose."""
        d = self.env.sim.data
        out = np.empty(SCENE_DIM)
        out[0:3] = d.site_xpos[self.robot.eef_site_id["right"]]
        out[3:7] = _mat_to_quat_xyzw(d.site_xmat[self.robot.eef_site_id["right"]])
        fingers = d.qpos[self.robot._ref_gripper_joint_pos_indexes["right"]]
        out[7:9] = (np.abs(fingers) < FINGER_CLOSED).astype(float)
        for k, b in enumerate(self.env.vessel_body_ids):
            out[9 + 7 * k : 12 + 7 * k] = d.xpos[b]
            w, x, y, z = d.xquat[b]
            out[12 + 7 * k : 16 + 7 * k] = (x, y, z, w)
        return out

    def fingers(self) -> np.ndarray:
        """Finger joint positions (m), for diagnostics."""
        return np.array(self.env.sim.data.qpos[self.robot._ref_gripper_joint_pos_indexes["right"]])

    def close(self) -> None:
        """Release the simulation."""
        self.env.close()


def _mat_to_quat_xyzw(mat) -> np.ndarray:
    import mujoco

    q = np.empty(4)
    mujoco.mju_mat2Quat(q, np.asarray(mat, dtype=float).reshape(9))
    return np.array([q[1], q[2], q[3], q[0]])


__all__ = ["SaltTabletop", "SimConfig", "TabletopSim", "TABLE_TOP_Z", "robosuite"]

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

import mujoco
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


class FastControl:
    """The Panda's control at the substeps between two actions, without robosuite's overhead.

    robosuite runs the arm's OSC and the gripper at every physics substep (50 per 0.1 s step),
    and at each it recomputes the action's size and limits, looks sites up by name, takes every
    Jacobian twice and updates observables that nobody here reads: about half of an episode's
    time. This is the same computation (robosuite's own code still sets each step's goal), and
    MuJoCo skips the wrist's force-torque sensors (``sensordata`` is not updated): the
    same numpy and MuJoCo calls on the same values, in the same order, writing the same
    controller attributes, so the simulation is bit for bit robosuite's (``test/test_tabletop.py``
    and ``bench/manip_episodes.py`` compare whole episodes).
    It applies only to this configuration (one Panda, OSC pose in the base frame, uncoupled,
    fixed impedance, no interpolators, lite physics, the simple gripper); :meth:`supports` says
    whether an environment has it.
    """

    def __init__(self, env):
        self.sim = env.sim
        robot = self.robot = env.robots[0]
        cc = robot.composite_controller
        self.arm = cc.part_controllers["right"]
        self.grip = cc.part_controllers["right_gripper"]
        model = self.sim.model
        arm = self.arm
        self.m, self.d = model._model, self.sim.data._data
        # The wrist's force-torque sensors feed only robosuite's observables, which nobody
        # reads here; computing them costs MuJoCo a pass over every body (mj_rnePostConstraint)
        # at each substep, and nothing else depends on it.
        self.m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
        self.ref_id = model.site_name2id(arm.ref_name)
        self.base_id = model.site_name2id(f"{arm.naming_prefix}{arm.part_name}_center")
        # The arm's base welded to the world (a fixed-base Panda): its pose is the same at
        # every substep, so it and the step's goal in the world are computed once per step,
        # and its Jacobian is zero, so the errors' base velocities are exactly 0.
        self.base_fixed = bool(self.m.body_weldid[self.m.site_bodyid[self.base_id]] == 0)
        self.goal = None  # (origin_pos, origin_ori, desired_world_pos, desired columns)
        self.d = self.views = self.grip_cmd = None  # set by new_goal, for the step's substeps
        # Index lists as slices where contiguous (the same elements, without fancy indexing)
        self.arm_qpos, self.arm_qvel = _index(arm.qpos_index), _index(arm.qvel_index)
        q = self.arm_qvel  # the arm's block of the mass matrix
        self.arm_block = (q, q) if isinstance(q, slice) else np.ix_(q, q)
        self.grip_qpos = _index(self.grip.qpos_index)
        self.grip_qvel = _index(self.grip.qvel_index)
        idx = robot._ref_actuators_indexes_dict
        self.arm_act, self.grip_act = _index(idx["right"]), _index(idx["right_gripper"])
        rng = model.actuator_ctrlrange
        self.arm_low, self.arm_high = rng[self.arm_act, 0], rng[self.arm_act, 1]
        self.grip_low, self.grip_high = rng[self.grip_act, 0], rng[self.grip_act, 1]
        g = self.grip  # SimpleGripController's action scaling, as it computes it each time
        ctrl_range = np.stack([g.actuator_min, g.actuator_max], axis=-1)
        self.grip_bias = 0.5 * (ctrl_range[:, 1] + ctrl_range[:, 0])
        self.grip_weight = 0.5 * (ctrl_range[:, 1] - ctrl_range[:, 0])
        self.nv = model.nv
        self.jacp = np.zeros((3, self.nv))  # mj_jacSite writes every entry
        self.jacr = np.zeros((3, self.nv))
        self.full_mass = np.ndarray(shape=(self.nv, self.nv), dtype=np.float64, order="C")
        self.kp_pos, self.kp_ori = np.array(arm.kp[0:3]), np.array(arm.kp[3:6])
        self.kd_pos, self.kd_ori = arm.kd[0:3], arm.kd[3:6]
        from robosuite.utils.control_utils import nullspace_torques, opspace_matrices

        self.opspace = _Compiled(opspace_matrices)
        self.nullspace = _Compiled(nullspace_torques)

    @staticmethod
    def supports(env) -> bool:
        """Whether ``env`` has exactly the configuration this reproduces."""
        from robosuite.controllers.parts.arm.osc import OperationalSpaceController
        from robosuite.controllers.parts.gripper.simple_grip import SimpleGripController

        if len(env.robots) != 1 or not env.lite_physics:
            return False
        robot = env.robots[0]
        parts = robot.composite_controller.part_controllers
        arm, grip = parts.get("right"), parts.get("right_gripper")
        return (
            set(parts) == {"right", "right_gripper"}
            and list(robot.composite_controller.arms) == ["right"]
            and type(arm) is OperationalSpaceController
            and type(grip) is SimpleGripController
            and arm.interpolator_pos is None
            and arm.interpolator_ori is None
            and grip.interpolator is None
            and arm.input_ref_frame == "base"
            and arm.uncoupling
            and arm.impedance_mode == "fixed"
            and arm.num_ref_sites == 1
            and arm.lite_physics
            and bool(grip.use_action_scaling)
            and all(robot._enabled_parts.get(p, False) for p in parts)
        )

    def new_goal(self, action) -> None:
        """``robot.control(action, policy_step=True)``: robosuite sets the goal, then a substep."""
        robot = self.robot
        robot.composite_controller.update_state()
        robot.composite_controller.set_goal(action)
        # What stays the same at all substeps of this step: MuJoCo's arrays (views of its own
        # MjData: robosuite's wrapper costs a call each), the base's pose and the goal in the
        # world (fixed base), and the gripper's command (its goal is the step's)
        d = self.d = self.sim.data._data
        self.views = (d.site_xpos, d.site_xmat, d.qpos, d.qvel, d.qM, d.qfrc_bias, d.ctrl)
        self.goal = self._goal(d) if self.base_fixed else None
        g = self.grip
        vels = self.grip_bias + self.grip_weight * np.array(g.goal_qvel)
        self.grip_cmd = (vels, _clip(vels, self.grip_low, self.grip_high))
        self.substep()
        # the proprioceptive history robosuite's observables read (kept as it keeps it)
        robot.recent_qpos.push(robot._joint_positions)
        robot.recent_actions.push(action)
        robot.recent_torques.push(robot.torques)

    def substep(self) -> None:
        """``robot.control(action, policy_step=False)`` for this configuration."""
        m, d, arm, grip = self.m, self.d, self.arm, self.grip
        site_xpos, site_xmat, qpos, qvel, mass, qfrc_bias, ctrl = self.views
        jacp, jacr = self.jacp, self.jacr
        # CompositeController.update_state: the controller's origin, the arm base's pose
        goal = self.goal if self.goal is not None else self._goal(d)
        arm.origin_pos, arm.origin_ori, desired_world_pos, desired = goal
        # OperationalSpaceController.run_controller -> Controller.update (lite physics: no
        # forward): the reference site's pose, velocities and Jacobians, joints, mass matrix
        if arm.new_update:
            mujoco.mj_jacSite(m, d, jacp, jacr, self.ref_id)
            arm.ref_pos[:] = site_xpos[self.ref_id]
            arm.ref_ori_mat[:, :] = site_xmat[self.ref_id].reshape([3, 3])
            arm.ref_pos_vel[:] = np.dot(jacp, qvel)
            arm.ref_ori_vel[:] = np.dot(jacr, qvel)
            arm.J_pos[:, :] = jacp[:, self.arm_qvel]
            arm.J_ori[:, :] = jacr[:, self.arm_qvel]
            arm.J_full[:3] = arm.J_pos
            arm.J_full[3:] = arm.J_ori
            arm.joint_pos = qpos[self.arm_qpos].copy()
            arm.joint_vel = qvel[self.arm_qvel].copy()
            mujoco.mj_fullM(m, self.full_mass, mass)
            # Fortran-ordered, as robosuite's fancy indexing leaves it: numba compiles
            # opspace_matrices and nullspace_torques per layout, each with its own roundings
            arm.mass_matrix = np.asfortranarray(self.full_mass[self.arm_block])
            arm.new_update = False
        cu0, cu1, cu2 = arm.ref_ori_mat.T.tolist()
        de0, de1, de2 = desired
        # control_utils.orientation_error: 0.5 (rc1 x rd1 + rc2 x rd2 + rc3 x rd3), each cross
        # product as np.cross computes it (a1 b2 - a2 b1, ...), in plain floats: no FMA, the
        # same roundings, a tenth of np.cross's time
        c0, c1, c2 = _cross(cu0, de0), _cross(cu1, de1), _cross(cu2, de2)
        ori_error = np.array(
            (
                0.5 * (c0[0] + c1[0] + c2[0]),
                0.5 * (c0[1] + c1[1] + c2[1]),
                0.5 * (c0[2] + c1[2] + c2[2]),
            )
        )
        position_error = desired_world_pos - arm.ref_pos
        if self.base_fixed:  # the base's velocity is exactly 0: v - 0 is v
            vel_pos_error = -arm.ref_pos_vel
            vel_ori_error = -arm.ref_ori_vel
        else:
            mujoco.mj_jacSite(m, d, jacp, jacr, self.base_id)
            vel_pos_error = -(arm.ref_pos_vel - np.dot(jacp, qvel))
            vel_ori_error = -(arm.ref_ori_vel - np.dot(jacr, qvel))
        desired_force = position_error * self.kp_pos + vel_pos_error * self.kd_pos
        desired_torque = ori_error * self.kp_ori + vel_ori_error * self.kd_ori
        # the machine code itself once known (a Python call less, 100 times per step)
        opspace, nullspace = (
            self.opspace.call or self.opspace,
            self.nullspace.call or self.nullspace,
        )
        _, lambda_pos, lambda_ori, nullspace_matrix = opspace(
            arm.mass_matrix, arm.J_full, arm.J_pos, arm.J_ori
        )
        decoupled_wrench = np.concatenate(
            [np.dot(lambda_pos, desired_force), np.dot(lambda_ori, desired_torque)]
        )
        torques = np.dot(arm.J_full.T, decoupled_wrench) + qfrc_bias[self.arm_qvel]
        torques += nullspace(
            arm.mass_matrix, nullspace_matrix, arm.initial_joint, arm.joint_pos, arm.joint_vel
        )
        arm.torques = torques
        arm.new_update = True
        # SimpleGripController.run_controller
        if grip.new_update:
            grip.joint_pos = qpos[self.grip_qpos].copy()
            grip.joint_vel = qvel[self.grip_qvel].copy()
            grip.new_update = False
        grip.vels, grip_ctrl = self.grip_cmd
        grip.new_update = True
        # FixedBaseRobot.control: clip to the actuators' ranges (np.clip's ufunc, without its
        # argument checks)
        ctrl[self.arm_act] = _clip(torques, self.arm_low, self.arm_high)
        ctrl[self.grip_act] = grip_ctrl

    def _goal(self, d) -> tuple:
        """The base's pose and the arm's goal in the world: (pos, ori, goal pos, goal columns)."""
        arm = self.arm
        origin_pos = np.array(d.site_xpos[self.base_id])
        origin_ori = np.array(d.site_xmat[self.base_id].reshape([3, 3]))
        desired_world_pos = origin_pos + np.dot(origin_ori, arm.goal_pos)
        desired = np.dot(origin_ori, arm.goal_ori).T.tolist()  # its columns
        return origin_pos, origin_ori, desired_world_pos, desired


class _Compiled:
    """A numba function called through the machine code of its first call's signature.

    numba's dispatcher works out the argument types on every call (about 10 us here, 100 times
    per step); the arrays this module passes keep their types (dtype, layout) from call to
    call, so the overload the first call chose is the one every call would choose. Anything
    but a numba dispatcher (robosuite without numba) is called as it is.
    """

    def __init__(self, function):
        self.function = function
        self.call = None

    def __call__(self, *args):
        if self.call is not None:
            return self.call(*args)
        out = self.function(*args)
        try:
            import numba

            key = tuple(numba.typeof(a) for a in args)
            self.call = self.function.overloads[key].entry_point
        except (AttributeError, KeyError, ImportError, ValueError):
            self.call = self.function  # not numba, or not found: the dispatcher every time
        return out


def _cross(a: list, b: list) -> tuple[float, float, float]:
    """``np.cross`` of two 3-vectors, operation for operation."""
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


_clip = np.core.umath.clip  # what np.clip calls for float arrays


def _index(indexes) -> slice | np.ndarray:
    """A slice for a contiguous, increasing index list; else the list as an index array."""
    idx = [int(i) for i in indexes]
    if idx and idx == list(range(idx[0], idx[-1] + 1)):
        return slice(idx[0], idx[-1] + 1)
    return np.array(idx, dtype=np.intp)


class SaltTabletop(Lift):
    """robosuite's Lift scene with the three vessels; poses come from ``episode_poses``.

    With ``fast_control`` (and a configuration :class:`FastControl` supports) a step runs the
    substeps that set no new goal through it, and skips robosuite's observables (no one reads
    them here): the same simulation, about twice as fast (``bench/manip_sim.py``).
    """

    def __init__(self, specs: tuple[VesselSpec, ...] = OBJECTS, fast_control: bool = True, **kw):
        self.specs = specs
        # [(position xyz, quaternion wxyz)] per object, set before every reset
        self.episode_poses = [((*s.home, s.rest_z), (1.0, 0.0, 0.0, 0.0)) for s in specs]
        self.fast_control = fast_control
        self._fast: FastControl | None = None
        super().__init__(**kw)

    def step(self, action):
        """As ``MujocoEnv.step``, with the substeps of :class:`FastControl` if it is on."""
        fast = self._fast_path()
        if fast is None:
            return super().step(action)
        if self.done:
            raise ValueError("executing action in terminated episode")
        self.timestep += 1
        for i in range(int(self.control_timestep / self.model_timestep)):
            self.sim.step1()
            if i == 0:
                fast.new_goal(action)
            else:
                fast.substep()
            self.sim.step2()
        self.cur_time += self.control_timestep
        return None, *self._post_action(action)

    def _fast_path(self) -> FastControl | None:
        if not self.fast_control:
            return None
        # A reset builds new controllers (and a hard one a new sim): look again after one.
        parts = self.robots[0].composite_controller.part_controllers
        if (
            self._fast is None
            or self._fast.sim is not self.sim
            or self._fast.arm is not parts.get("right")
        ):
            self._fast = FastControl(self) if FastControl.supports(self) else None
            if self._fast is None:
                self.fast_control = False  # say so once: the plain step from now on
        return self._fast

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
    #: The same simulation through :class:`FastControl` (False: robosuite's own step, slower).
    fast_control: bool = True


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
            fast_control=self.config.fast_control,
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

    def set_arm(self, q) -> np.ndarray:
        """Put the arm at joint angles ``q`` (7, rad) at rest, as a reset does; the scene state."""
        q = np.asarray(q, dtype=float).reshape(7)
        d = self.env.sim.data
        d.qpos[self.robot._ref_joint_pos_indexes] = q
        d.qvel[self.robot._ref_joint_vel_indexes] = 0.0
        self.env.sim.forward()
        self.robot.controller_reset_hint = True
        self._reset_controller()
        return self.scene()

    def null_space_postures(self, amplitudes, tol: float = 1e-5, iterations: int = 50):
        """Joint angles with the current end-effector pose and other elbow postures.

        For each amplitude a (rad), the arm moves by a along the null space of its end-effector
        Jacobian (the 7-DOF arm's one redundant direction), then Gauss-Newton steps on the pose
        error bring the end effector back (position within ``tol`` m, orientation within
        ``tol`` rad). The current posture is restored afterwards. Returns [(a, q or None)]:
        None where no posture within the joint limits was found.
        """
        m, d = self.env.sim.model._model, self.env.sim.data._data
        site = self.robot.eef_site_id["right"]
        qi, vi = self.robot._ref_joint_pos_indexes, self.robot._ref_joint_vel_indexes
        limits = m.jnt_range[[m.dof_jntid[v] for v in vi]]
        q0 = d.qpos[qi].copy()
        mujoco.mj_forward(m, d)
        p0, r0 = d.site_xpos[site].copy(), d.site_xmat[site].reshape(3, 3).copy()
        jacp, jacr = np.zeros((3, m.nv)), np.zeros((3, m.nv))

        def jac() -> np.ndarray:
            mujoco.mj_jacSite(m, d, jacp, jacr, site)
            return np.vstack([jacp[:, vi], jacr[:, vi]])

        out = []
        for a in amplitudes:
            d.qpos[qi] = q0
            mujoco.mj_forward(m, d)
            n = np.linalg.svd(jac())[2][-1]  # the direction the end effector does not see
            q = q0 + float(a) * n * np.sign(n[np.argmax(np.abs(n))])
            found = None
            for _ in range(iterations):
                d.qpos[qi] = q
                mujoco.mj_forward(m, d)
                r = d.site_xmat[site].reshape(3, 3)
                err = np.concatenate(
                    [
                        p0 - d.site_xpos[site],
                        0.5 * sum(np.cross(r[:, k], r0[:, k]) for k in range(3)),
                    ]
                )
                if np.abs(err).max() < tol:
                    found = q.copy()
                    break
                q = q + np.linalg.lstsq(jac(), err, rcond=None)[0]
            inside = found is not None and bool(
                ((found >= limits[:, 0]) & (found <= limits[:, 1])).all()
            )
            out.append((float(a), found if inside else None))
        d.qpos[qi] = q0
        mujoco.mj_forward(m, d)
        return out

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

    def joints(self) -> np.ndarray:
        """The arm's 7 joint angles (rad) and 7 joint velocities (rad/s), [14].

        What the 20D state leaves out: the end-effector pose fixes all but the arm's null-space
        (elbow) posture, and nothing of the joints' velocities.
        """
        d = self.env.sim.data
        return np.concatenate(
            [
                d.qpos[self.robot._ref_joint_pos_indexes],
                d.qvel[self.robot._ref_joint_vel_indexes],
            ]
        )

    def fingers(self) -> np.ndarray:
        """Finger joint positions (m), for diagnostics."""
        return np.array(self.env.sim.data.qpos[self.robot._ref_gripper_joint_pos_indexes["right"]])

    def close(self) -> None:
        """Release the simulation."""
        self.env.close()


def _mat_to_quat_xyzw(mat) -> np.ndarray:
    q = np.empty(4)
    mujoco.mju_mat2Quat(q, np.asarray(mat, dtype=float).reshape(9))
    return np.array([q[1], q[2], q[3], q[0]])


__all__ = ["SaltTabletop", "SimConfig", "TabletopSim", "TABLE_TOP_Z", "robosuite"]

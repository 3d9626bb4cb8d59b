"""The boundary between a task's conventions and ROS's (REP 103), checked both ways.

The car's heading is the paper's (from +y towards +x); ROS yaw runs counter-clockwise from +x,
and a positive angular.z turns left. The strongest check is the physics: a unicycle driven in
ROS's conventions by the converted command must land where the task's own step puts the car.
"""

from __future__ import annotations

import math

import pytest
import torch

from salt_ros.core.errors import InvalidInputError
from salt_ros.envs import make_env


@pytest.fixture(scope="module")
def car():
    return make_env("dubins")


def test_heading_maps_to_yaw_counter_clockwise_from_x(car):
    # facing +y (phi 0) is yaw pi/2; facing +x (phi pi/2) is yaw 0; facing -x is yaw pi
    for phi, yaw in ((0.0, math.pi / 2), (math.pi / 2, 0.0), (3 * math.pi / 2, math.pi)):
        x, y, z, got = car.pose_of_state(torch.tensor([1.0, -2.0, phi]))
        assert (x, y, z) == (1.0, -2.0, 0.0)
        assert math.isclose(math.cos(got), math.cos(yaw), abs_tol=1e-6)
        assert math.isclose(math.sin(got), math.sin(yaw), abs_tol=1e-6)
        assert -math.pi < got <= math.pi


def test_state_of_pose_inverts_pose_of_state(car):
    gen = torch.Generator().manual_seed(0)
    for s in car.sample_states(200, gen):
        x, y, _, yaw = car.pose_of_state(s)
        back = car.state_of_pose(x, y, yaw)
        assert back[:2].tolist() == pytest.approx(s[:2].tolist(), abs=1e-6)
        d = float(torch.remainder(back[2] - s[2] + math.pi, 2 * math.pi) - math.pi)
        assert abs(d) < 1e-5
        assert 0.0 <= float(back[2]) < 2 * math.pi


def test_a_positive_turn_rate_of_the_task_is_a_clockwise_ros_turn(car):
    forward, turn = car.twist_of_action(torch.tensor([1.5]))
    assert forward == pytest.approx(1.0) and turn == pytest.approx(-1.5)
    assert car.action_of_twist(forward, turn).tolist() == pytest.approx([1.5])
    assert car.twist_of_action(torch.tensor([9.0]))[1] == pytest.approx(-2.0)  # clipped


def test_a_ros_unicycle_driven_by_the_converted_command_follows_the_task_step(car):
    """x' = v cos(yaw), y' = v sin(yaw), yaw' = wz, integrated exactly over dt."""
    gen = torch.Generator().manual_seed(1)
    states = car.sample_states(100, gen)
    actions = car.action_space.sample(100, gen)
    expected = car.step(states, actions)
    for s, a, want in zip(states, actions, expected, strict=True):
        x, y, _, yaw = car.pose_of_state(s)
        v, wz = car.twist_of_action(a)
        t = car.dt
        if abs(wz) < 1e-9:
            nx, ny = x + v * t * math.cos(yaw), y + v * t * math.sin(yaw)
        else:
            nx = x + v / wz * (math.sin(yaw + wz * t) - math.sin(yaw))
            ny = y - v / wz * (math.cos(yaw + wz * t) - math.cos(yaw))
        got = car.state_of_pose(nx, ny, yaw + wz * t)
        assert got[:2].tolist() == pytest.approx(want[:2].tolist(), abs=1e-4)
        d = float(torch.remainder(got[2] - want[2] + math.pi, 2 * math.pi) - math.pi)
        assert abs(d) < 1e-4


def test_twists_the_car_cannot_drive_are_refused_with_the_reason(car):
    with pytest.raises(InvalidInputError, match="drives at 1 m/s"):
        car.action_of_twist(0.3, 0.0)
    with pytest.raises(InvalidInputError, match="not finite"):
        car.action_of_twist(1.0, math.nan)


def test_a_task_without_a_planar_robot_says_so():
    arm = make_env("robosuite")
    with pytest.raises(NotImplementedError, match="planar pose"):
        arm.pose_of_state(torch.zeros(arm.state_space.dim))
    with pytest.raises(NotImplementedError, match="velocities"):
        arm.twist_of_action(torch.zeros(arm.action_space.dim))


def test_quaternions_and_yaw_convert_both_ways():
    from salt_ros.ros.conversions import quaternion_of_yaw, yaw_of_quaternion

    for yaw in (-3.0, -1.2, 0.0, 0.4, math.pi / 2, 3.1):
        assert yaw_of_quaternion(*quaternion_of_yaw(yaw)) == pytest.approx(yaw, abs=1e-9)
    assert yaw_of_quaternion(0.0, 0.0, 0.7071068, 0.7071068) == pytest.approx(math.pi / 2, 1e-6)

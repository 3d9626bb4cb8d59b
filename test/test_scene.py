"""What the operator page draws comes from the environment, in one vocabulary for every task.

Protects "the page gets its scene from the server, with no task branches": each built-in
environment declares its scene in the layers ``docs/web.md`` lists (bounds, screen axes, walls,
goal line, objects, robot, trail) with indices that point into its own state, the walls lie
where the failure margin says, the value map's states are the environment's own, and app.js
names no task or environment.
"""

import math
from pathlib import Path

import pytest
import torch

from salt_ros.envs import make_env

ROOT = Path(__file__).resolve().parents[1]
AXES = {"x", "-x", "y", "-y"}


@pytest.mark.parametrize("name", ["dubins", "robosuite"])
def test_a_scene_declares_its_layers_with_indices_into_the_state(name):
    env = make_env(name)
    s = env.scene()
    x0, y0, x1, y1 = s["bounds"]
    assert all(math.isfinite(v) for v in s["bounds"]) and x0 < x1 and y0 < y1
    right, up = s["screen"]["right"], s["screen"]["up"]
    assert {right, up} <= AXES and right.strip("-") != up.strip("-")
    dim = env.state_space.dim
    robot = s["robot"]
    assert robot["shape"] in ("car", "gripper")
    assert all(0 <= i < dim for i in robot["index"].values())
    for key in ("trail",):
        if key in s:
            assert all(0 <= i < dim for i in s[key].values())
    for o in s.get("objects", []):
        assert all(0 <= i < dim for i in o["index"].values()) and o["radius"] > 0
    for wx0, wy0, wx1, wy1 in s.get("walls", []):
        assert x0 <= wx0 < wx1 <= x1 and y0 <= wy0 < wy1 <= y1


def test_the_navigation_walls_are_where_the_failure_margin_is_and_the_goal_line_its_goals():
    env = make_env("dubins")
    s = env.scene()
    centres = torch.tensor([[(a + c) / 2, (b + d) / 2, 0.0] for a, b, c, d in s["walls"]])
    assert bool((env.failure_margin(centres) > 0).all())
    line = s["goal_line"]
    ends = torch.tensor([[line["y"][0]], [line["y"][1]]])
    env.check_goals(ends)  # both ends of the drawn line are goals (raises if not)
    assert line["x"] == env.params.goal_x


def test_the_value_map_is_the_plane_at_the_cars_heading_and_the_tabletop_has_none():
    env = make_env("dubins")
    state = torch.tensor([1.0, -2.0, 0.7])
    m = env.value_map(state, 5)
    assert m["states"].shape == (25, 3)
    env.check_states(m["states"])  # every map state is a state of the environment
    assert bool((m["states"][:, 2] == 0.7).all()) and m["at"] == pytest.approx(state.tolist())
    # row j is y_j, column i is x_i, spanning the state space
    grid = m["states"].reshape(5, 5, 3)
    assert grid[0, :, 0].tolist() == pytest.approx(torch.linspace(*m["x"], 5).tolist())
    assert grid[:, 0, 1].tolist() == pytest.approx(torch.linspace(*m["y"], 5).tolist())
    assert m["key"] != env.value_map(torch.tensor([1.0, -2.0, 0.9]), 5)["key"]
    tabletop = make_env("robosuite")
    assert tabletop.value_map(tabletop.sample_states(1)[0], 5) is None


def test_the_page_names_no_task_and_no_environment():
    js = (ROOT / "salt_ros/ros/web/app.js").read_text()
    for word in ("dubins", "robosuite", "manip", "nav", "scene.kind"):
        assert f'"{word}"' not in js and f"'{word}'" not in js, word
    assert "scene.kind" not in js

"""Pictures of the navigation task: the Fig. 3 panel and the learning curves (PNG)."""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402
from matplotlib.patches import Circle, Rectangle  # noqa: E402

from salt_ros.core.batching import batched_forward  # noqa: E402
from salt_ros.core.outcome import Outcome, outcome_name  # noqa: E402
from salt_ros.envs.dubins import DubinsCorridor  # noqa: E402
from salt_ros.rollouts.batched import rollout_outcomes  # noqa: E402
from salt_ros.safety.goal_search import (  # noqa: E402
    ALTERNATIVE,
    ContinuousSearchConfig,
    continuous_goal_search,
)
from salt_ros.safety.monitor import Monitor  # noqa: E402

GOAL_COLOURS = {-3.0: "tab:blue", 0.0: "tab:green", 3.0: "tab:purple"}


def draw_world(ax, env: DubinsCorridor) -> None:
    """Walls in grey, world bounds, equal aspect."""
    p = env.params
    w, b = p.world_half, p.border
    walls = [
        (-w, -w, 2 * w, b),
        (-w, w - b, 2 * w, b),
        (-w, -w, b, 2 * w),
        (w - b, -w, b, 2 * w),
        (-p.wall_half_width, p.gap_half, 2 * p.wall_half_width, w - p.gap_half),
        (-p.wall_half_width, -w, 2 * p.wall_half_width, w - p.gap_half),
    ]
    for x, y, dx, dy in walls:
        ax.add_patch(Rectangle((x, y), dx, dy, color="0.45", zorder=3))
    ax.set_xlim(-w, w)
    ax.set_ylim(-w, w)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")


def draw_goal(ax, env: DubinsCorridor, gy: float, colour: str, label: str | None = None) -> None:
    """The target disc of goal (3, gy)."""
    ax.add_patch(
        Circle(
            (env.params.goal_x, gy),
            env.params.goal_radius,
            fill=False,
            ec=colour,
            lw=2,
            zorder=4,
            label=label,
        )
    )


def trajectory(env: DubinsCorridor, policy, s0: torch.Tensor, gy: float) -> tuple[np.ndarray, int]:
    """Positions of one rollout up to its outcome, and the Outcome (TIMED_OUT if none)."""
    s = s0.reshape(1, 3).clone()
    g = torch.tensor([[gy]])
    pts = [s[0, :2].numpy().copy()]
    outcome = Outcome.TIMED_OUT
    with torch.inference_mode():
        for _ in range(env.horizon):
            s = env.step(s, policy(torch.cat([s, g], dim=1)))
            pts.append(s[0, :2].numpy().copy())
            if float(env.failure_margin(s)[0]) > 0:
                outcome = Outcome.FAILED
                break
            if float(env.target_margin(s, g)[0]) <= 0:
                outcome = Outcome.REACHED
                break
    return np.array(pts), outcome


def find_showcase_start(
    env: DubinsCorridor,
    policy,
    monitor: Monitor,
    gy: float,
    search: ContinuousSearchConfig,
    seed: int = 3,
) -> tuple[torch.Tensor, object] | None:
    """A start from which the policy fails for (3, gy) and the search finds a goal that works.

    Looks at seeded free starts on the left half of the world (the interesting side of the
    passage) and returns the first whose unsafe request gets an alternative that truly succeeds.
    """
    gen = torch.Generator().manual_seed(seed)
    s = env.sample_free_states(4000, gen, clearance=0.5)
    s = s[s[:, 0] < -1.5]
    out = rollout_outcomes(env, policy, s, torch.full((s.shape[0], 1), gy))
    v = monitor.values(s, torch.full((s.shape[0], 1), gy))
    cands = torch.nonzero((out.outcome == Outcome.FAILED) & (v > 0))[:, 0]
    for i in cands[:200].tolist():
        res = continuous_goal_search(monitor, s[i], torch.tensor([gy]), search, gen)
        if res.status != ALTERNATIVE:
            continue
        _, oc = trajectory(env, policy, s[i], float(res.goal[0]))
        if oc == Outcome.REACHED:  # an Outcome: REACHED is 0 (1 is FAILED)
            return s[i], res
    return None


def value_slice(
    env: DubinsCorridor, fn, gy: float, phi: float = 0.0, n: int = 201
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Fn over an (x, y) grid at fixed heading and goal: (xs, ys, values[ny, nx])."""
    w = env.params.world_half
    xs = torch.linspace(-w, w, n)
    ys = torch.linspace(-w, w, n)
    gx, gyy = torch.meshgrid(xs, ys, indexing="xy")
    aug = torch.stack(
        [gx.reshape(-1), gyy.reshape(-1), torch.full((n * n,), phi), torch.full((n * n,), gy)],
        dim=1,
    )
    v = fn(aug).reshape(n, n)
    return xs.numpy(), ys.numpy(), v.numpy()


def fig3(
    env: DubinsCorridor,
    policy,
    monitor: Monitor,
    demos: dict[str, np.ndarray],
    out: Path,
    search: ContinuousSearchConfig | None = None,
    ood_goal: float = 2.0,
) -> dict:
    """The Fig. 3 panel: demonstrations, V at phi = 0 for the OOD goal, g_h vs g_r rollouts."""
    fig, axes = plt.subplots(1, 3, figsize=(16, 5.4))
    # (a) demonstrations per goal
    ax = axes[0]
    draw_world(ax, env)
    goals = demos["goals"][:, 0]
    for tid in np.unique(demos["traj"]):
        m = demos["traj"] == tid
        gy = float(goals[m][0])
        ax.plot(
            demos["states"][m, 0],
            demos["states"][m, 1],
            color=GOAL_COLOURS.get(gy, "k"),
            lw=0.7,
            alpha=0.6,
        )
    for gy, c in GOAL_COLOURS.items():
        draw_goal(ax, env, gy, c, label=f"g = (3, {gy:+.0f})")
    ax.legend(loc="lower left", fontsize=8)
    ax.set_title(f"(a) {len(np.unique(demos['traj']))} expert demonstrations")

    # (b) learned V at phi = 0 for the OOD goal, with the true zero level from rollouts
    ax = axes[1]
    xs, ys, v = value_slice(env, lambda a: batched_forward(monitor.module, a), ood_goal)
    lim = float(np.quantile(np.abs(v), 0.95))
    im = ax.pcolormesh(xs, ys, v, cmap="RdBu_r", vmin=-lim, vmax=lim, shading="auto")
    ax.contour(xs, ys, v, levels=[0.0], colors="k", linewidths=1.5)

    def truth(aug):
        s, g = env.split(aug)
        return rollout_outcomes(env, policy, s, g).success.float() - 0.5

    xs2, ys2, t = value_slice(env, truth, ood_goal, n=101)
    ax.contour(xs2, ys2, -t, levels=[0.0], colors="gold", linewidths=1.2, linestyles="--")
    draw_world(ax, env)
    draw_goal(ax, env, ood_goal, "k")
    fig.colorbar(im, ax=ax, fraction=0.046, label="V(s; g) [m^2]")
    ax.set_title(f"(b) V at phi = 0, g = (3, {ood_goal:+.0f}); black V = 0, gold: truth")

    # (c) requested vs suggested goal from one start
    ax = axes[2]
    draw_world(ax, env)
    info: dict = {"ood_goal": ood_goal}
    search = search or ContinuousSearchConfig()
    info["search_threshold"] = search.threshold
    found = find_showcase_start(env, policy, monitor, ood_goal, search)
    if found is not None:
        s0, res = found
        gr = float(res.goal[0])
        p_h, o_h = trajectory(env, policy, s0, ood_goal)
        p_r, o_r = trajectory(env, policy, s0, gr)
        ax.plot(p_h[:, 0], p_h[:, 1], color="tab:red", lw=2, label=f"g_h = (3, {ood_goal:+.2f})")
        ax.plot(p_r[:, 0], p_r[:, 1], color="tab:green", lw=2, label=f"g_r = (3, {gr:+.2f})")
        ax.plot(p_h[-1, 0], p_h[-1, 1], "x", color="tab:red", ms=12, mew=3, zorder=5)
        draw_goal(ax, env, ood_goal, "tab:red")
        draw_goal(ax, env, gr, "tab:green")
        ax.arrow(
            float(s0[0]),
            float(s0[1]),
            0.5 * math.sin(float(s0[2])),
            0.5 * math.cos(float(s0[2])),
            width=0.06,
            color="k",
            zorder=6,
        )
        ax.legend(loc="lower left", fontsize=8)
        ax.set_title(
            f"(c) V(s, g_h) = {res.requested_value:+.3f} -> suggest g_r, V = {res.value:+.3f}"
        )
        info.update(
            start=[round(float(x), 3) for x in s0],
            requested_value=res.requested_value,
            suggested_goal=gr,
            suggested_value=res.value,
            requested_outcome=outcome_name(o_h),
            suggested_outcome=outcome_name(o_r),
            candidates_evaluated=res.candidates_evaluated,
        )
    else:
        ax.set_title("(c) no start found where the request fails and a suggestion succeeds")
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return info


def learning_curves(curves: dict[str, dict], bc_history: dict | None, out: Path) -> None:
    """Validation F1 against wall time for each value solver, and the BC losses."""
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.2))
    ax = axes[0]
    for name, info in curves.items():
        pts = [p for p in info["curve"] if "val_f1" in p]
        ax.plot([p["seconds"] for p in pts], [p["val_f1"] for p in pts], marker=".", label=name)
    ax.set_xscale("log")
    ax.set_xlabel("wall time [s] (2 CPU cores)")
    ax.set_ylabel("F1 on 20,000 held-out (s, g)")
    ax.set_title("value learning")
    ax.grid(alpha=0.3)
    ax.legend()
    ax = axes[1]
    if bc_history:
        ax.plot(bc_history["train_loss"], label="train")
        ax.plot(bc_history["val_loss"], label="held-out")
        ax.set_yscale("log")
        ax.legend()
    ax.set_xlabel("epoch")
    ax.set_ylabel("MSE [(rad/s)^2]")
    ax.set_title("behaviour cloning")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)


def suggestion_reliability_plot(rows: list[dict], out: Path) -> None:
    """Share of suggestions that really work, and share of requests that get one, vs threshold."""
    thr = [r["threshold"] for r in rows]
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    ax.plot(thr, [r["worked_pct_of_suggested"] for r in rows], "o-", label="suggestion works")
    ax.plot(thr, [r["suggested_pct"] for r in rows], "s--", label="a suggestion is found")
    ax.set_xlabel("search threshold tau (suggest only goals with V <= tau) [m^2]")
    ax.set_ylabel("% of rejected, truly failing requests")
    ax.set_title(f"suggestions on {rows[0]['requests']} held-out unsafe requests")
    ax.set_ylim(0, 102)
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)

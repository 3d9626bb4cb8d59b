"""Grid dynamic programming for the discrete-time reach-avoid problem, and its expert controller.

The solver works on a regular (x, y, phi) grid for one fixed goal. It holds the turn rate for
``macro_steps`` control steps between grid updates, so that one update moves the car across
more than one cell (a 0.1 s step is shorter than a cell, and semi-Lagrangian interpolation over
sub-cell steps smears the value). With ``F(s, u)`` that macro step and ``H(s, u)`` the largest
failure margin at its intermediate states, value iteration runs

    V_0(s)     = max(h(s), l(s))
    V_{k+1}(s) = max(h(s), min(l(s), min_u max(H(s, u), V_k(F(s, u))))),

so ``V_k(s) <= 0`` exactly when the car can reach the target within k macro steps without
failing (on the grid). The failure margin is inflated by ``safety_margin`` so that the expert
keeps clearance from the walls. The expert is the minimum-time controller of that solution:
at s it finds the smallest k with ``V_k(s) <= 0`` and picks the turn rate that minimises
``max(H, V_{k-1}(F(s, u)))``, which makes progress towards the goal every macro step.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from salt_ros.core.outcome import Outcome
from salt_ros.envs.dubins import TWO_PI, DubinsCorridor
from salt_ros.experts.grid import Grid


@dataclass
class ExpertConfig:
    """Settings of the grid solve and of demonstration collection."""

    grid: tuple[int, int, int] = (101, 101, 72)
    n_omegas: int = 9
    macro_steps: int = 3
    safety_margin: float = 0.1
    max_iterations: int = 200
    tolerance: float = 1e-5
    train_goals: tuple[float, ...] = (-3.0, 0.0, 3.0)
    demos_per_goal: int = 50
    start_clearance: float = 0.2
    seed: int = 0

    @classmethod
    def from_dict(cls, d: dict) -> ExpertConfig:
        """Build from a config mapping, ignoring nothing silently (unknown keys raise)."""
        d = dict(d)
        for key in ("grid", "train_goals"):
            if key in d:
                d[key] = tuple(d[key])
        return cls(**d)


@dataclass
class ExpertSolution:
    """The value sequence V_0..V_K of one goal on one grid."""

    goal_y: float
    grid: Grid
    omegas: torch.Tensor
    values: torch.Tensor  # [K + 1, nx, ny, nphi], non-increasing in k
    solve_seconds: float
    iterations: int
    converged: bool
    info: dict = field(default_factory=dict)

    @property
    def final(self) -> torch.Tensor:
        """The converged (or last) value function."""
        return self.values[-1]


class GridReachAvoidSolver:
    """Value iteration for the Dubins reach-avoid problem on a regular grid."""

    def __init__(self, env: DubinsCorridor, config: ExpertConfig):
        self.env = env
        self.config = config
        w = env.params.world_half
        nx, ny, nphi = config.grid
        self.grid = Grid((-w, -w, 0.0), (w, w, TWO_PI), (nx, ny, nphi), (False, False, True))
        om = env.params.omega_max
        self.omegas = torch.linspace(-om, om, config.n_omegas)

    def inflated_failure(self, states: torch.Tensor) -> torch.Tensor:
        """Failure margin with the expert's extra clearance."""
        return self.env.failure_margin(states) + self.config.safety_margin

    def macro_step(
        self, states: torch.Tensor, omega: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Hold omega for ``macro_steps`` steps: final states and max inflated h before the end."""
        s = states
        h_mid = torch.full((states.shape[0],), -torch.inf)
        om = omega.expand(states.shape[0]) if omega.ndim == 0 else omega
        for k in range(self.config.macro_steps):
            s = self.env.step(s, om)
            if k < self.config.macro_steps - 1:
                h_mid = torch.maximum(h_mid, self.inflated_failure(s))
        return s, h_mid

    def solve(self, goal_y: float, progress: bool = True) -> ExpertSolution:
        """Run value iteration to convergence (or ``max_iterations``) for goal (3, goal_y)."""
        t0 = time.perf_counter()
        nodes = self.grid.nodes()
        goals = torch.full((nodes.shape[0], 1), float(goal_y))
        h = self.inflated_failure(nodes)
        lm = self.env.target_margin(nodes, goals)
        stencils = []
        for om in self.omegas:
            nxt, h_mid = self.macro_step(nodes, om)
            idx, w = self.grid.stencil(nxt)
            stencils.append((idx, w, h_mid))
        v = torch.maximum(h, lm)
        values = [v.clone()]
        converged = False
        bar = tqdm(
            range(self.config.max_iterations),
            desc=f"grid DP g_y={goal_y:+.1f}",
            disable=not progress,
            leave=False,
        )
        for _ in bar:
            best = torch.full_like(v, torch.inf)
            for idx, w, h_mid in stencils:
                cand = torch.maximum(h_mid, (v[idx] * w).sum(dim=1))
                best = torch.minimum(best, cand)
            v_new = torch.maximum(h, torch.minimum(lm, best))
            delta = float((v_new - v).abs().max())
            v = v_new
            values.append(v.clone())
            bar.set_postfix(delta=f"{delta:.2e}")
            if delta < self.config.tolerance:
                converged = True
                break
        shape = self.grid.shape
        stack = torch.stack(values).reshape(len(values), *shape)
        seconds = time.perf_counter() - t0
        return ExpertSolution(
            goal_y=float(goal_y),
            grid=self.grid,
            omegas=self.omegas,
            values=stack,
            solve_seconds=seconds,
            iterations=len(values) - 1,
            converged=converged,
        )


class GridExpert:
    """Minimum-time reach-avoid controller over one or more grid solutions (one per goal)."""

    def __init__(self, solver: GridReachAvoidSolver, solutions: dict[float, ExpertSolution]):
        self.solver = solver
        self.solutions = solutions

    def macro_action(self, states: torch.Tensor, goal_y: float) -> torch.Tensor:
        """Turn rate to hold for the next macro step, for states [B, 3] and one goal."""
        sol = self.solutions[float(goal_y)]
        grid = sol.grid
        vk = grid.interpolate(sol.values, states)  # [K + 1, B]
        reachable = vk <= 0.0
        k_star = torch.where(
            reachable.any(dim=0),
            reachable.float().argmax(dim=0),
            torch.full((states.shape[0],), sol.values.shape[0] - 1),
        )
        k_prev = (k_star - 1).clamp(min=0)
        scores = []
        for om in sol.omegas:
            nxt, h_mid = self.solver.macro_step(states, om)
            v_next = grid.interpolate(sol.values, nxt)  # [K + 1, B]
            v_sel = v_next.gather(0, k_prev.unsqueeze(0)).squeeze(0)
            scores.append(torch.maximum(h_mid, v_sel))
        best = torch.stack(scores, dim=1).argmin(dim=1)
        return sol.omegas[best]

    def rollout(self, starts: torch.Tensor, goal_y: float) -> list[dict]:
        """Run the expert from each start until it reaches, fails or times out.

        Returns one record per start: states [T + 1, 3], actions [T], and the outcome.
        """
        env = self.solver.env
        m = self.solver.config.macro_steps
        b = starts.shape[0]
        goals = torch.full((b, 1), float(goal_y))
        s = starts.clone()
        states = [s.clone()]
        actions = []
        done = torch.zeros(b, dtype=torch.bool)
        outcome = torch.full((b,), int(Outcome.TIMED_OUT), dtype=torch.long)  # until it ends
        end = torch.full((b,), env.horizon, dtype=torch.long)
        l0 = env.target_margin(s, goals)
        h0 = env.failure_margin(s)
        outcome[h0 > 0] = Outcome.FAILED
        outcome[(h0 <= 0) & (l0 <= 0)] = Outcome.REACHED
        done |= outcome != Outcome.TIMED_OUT
        end[done] = 0
        t = 0
        while t < env.horizon and not bool(done.all()):
            om = self.macro_action(s, goal_y)
            for _ in range(m):
                if t >= env.horizon:
                    break
                s = env.step(s, om)
                t += 1
                states.append(s.clone())
                actions.append(om.clone())
                lm = env.target_margin(s, goals)
                hm = env.failure_margin(s)
                fail = (~done) & (hm > 0)
                reach = (~done) & (hm <= 0) & (lm <= 0)
                outcome[fail] = Outcome.FAILED
                outcome[reach] = Outcome.REACHED
                end[fail | reach] = t
                done |= fail | reach
        st = torch.stack(states, dim=1)
        ac = torch.stack(actions, dim=1) if actions else torch.zeros(b, 0)
        records = []
        for i in range(b):
            e = int(end[i])
            records.append(
                {
                    "states": st[i, : e + 1],
                    "actions": ac[i, :e],
                    "outcome": int(outcome[i]),
                    "goal_y": float(goal_y),
                }
            )
        return records


def collect_demonstrations(
    expert: GridExpert, config: ExpertConfig, progress: bool = True
) -> tuple[dict[str, np.ndarray], dict]:
    """Collect ``demos_per_goal`` successful trajectories per training goal from free starts.

    Returns arrays (states, actions, goals, traj index, start states) and statistics, including
    the expert's success rate over every start it was given.
    """
    env = expert.solver.env
    gen = torch.Generator().manual_seed(config.seed)
    obs, act, goal, traj, starts = [], [], [], [], []
    stats: dict = {}
    tid = 0
    for gy in tqdm(config.train_goals, desc="demonstrations", disable=not progress):
        kept, tried, reached = 0, 0, 0
        max_tries = 64 * max(20, 4 * config.demos_per_goal)
        while kept < config.demos_per_goal:
            if tried >= max_tries:
                raise RuntimeError(
                    f"expert reached goal (3, {gy:+.2f}) in only {kept} of {tried} rollouts; "
                    "refusing to loop forever (check the grid solve)"
                )
            s0 = env.sample_free_states(64, gen, clearance=config.start_clearance)
            for rec in expert.rollout(s0, gy):
                tried += 1
                if rec["outcome"] != Outcome.REACHED:
                    continue
                reached += 1
                if kept >= config.demos_per_goal:
                    continue
                n = rec["actions"].shape[0]
                if n == 0:
                    continue  # a start already inside the target teaches nothing
                obs.append(rec["states"][:-1])
                act.append(rec["actions"])
                goal.append(torch.full((n, 1), gy))
                traj.append(torch.full((n,), tid, dtype=torch.long))
                starts.append(rec["states"][0])
                tid += 1
                kept += 1
        stats[f"{gy:+.1f}"] = {"tried": tried, "reached": reached, "success_rate": reached / tried}
    arrays = {
        "states": torch.cat(obs).numpy(),
        "actions": torch.cat(act).numpy(),
        "goals": torch.cat(goal).numpy(),
        "traj": torch.cat(traj).numpy(),
        "starts": torch.stack(starts).numpy(),
    }
    return arrays, stats


def build_expert(
    env: DubinsCorridor, config: ExpertConfig, progress: bool = True
) -> tuple[GridExpert, dict]:
    """Solve the grid problem for every training goal; returns the expert and solve statistics."""
    solver = GridReachAvoidSolver(env, config)
    solutions, info = {}, {}
    for gy in config.train_goals:
        sol = solver.solve(gy, progress=progress)
        solutions[float(gy)] = sol
        info[f"{gy:+.1f}"] = {
            "iterations": sol.iterations,
            "converged": sol.converged,
            "solve_seconds": round(sol.solve_seconds, 2),
            "reachable_fraction": float((sol.final <= 0).float().mean()),
        }
    return GridExpert(solver, solutions), info


def main(argv: list[str] | None = None) -> None:
    """Command line: solve the grid problem and write demonstrations to an .npz file."""
    from salt_ros.core.config import load_stage_config, stage_parser
    from salt_ros.core.model_store import record_data
    from salt_ros.envs import make_env

    ap = stage_parser(__doc__)
    ap.add_argument("--out", default=None, help="demonstrations .npz (default: from config)")
    args = ap.parse_args(argv)
    cfg = load_stage_config(args)
    env = make_env(cfg["env"])
    ecfg = ExpertConfig.from_dict(cfg["expert"])
    expert, info = build_expert(env, ecfg)
    arrays, stats = collect_demonstrations(expert, ecfg)
    out = Path(args.out or cfg["paths"]["demos"])
    out.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(out, **arrays)
    summary = {
        "grid_nodes": int(np.prod(ecfg.grid)),
        "solve": info,
        "demonstrations": stats,
        "pairs": int(arrays["actions"].shape[0]),
    }
    record_data(out.parent, out.name, kind="demonstrations", config=cfg["expert"], info=summary)
    print(summary, f"-> {out}")


if __name__ == "__main__":
    main()

"""Whether a watching monitor's stop on the tabletop prevents the failure it flagged.

Table II's 'any step' rows count a flag raised before a failing episode ends as caught. A
robot that stops at that flag is better off only if the stop itself prevents the failure. This
probe replays each flagged test episode of the episode store in the simulator (the same seed,
the same policy, checked to reach the recorded scene at the flag), sends the executor's safe
zero command from the flag on, for ``hold`` steps, and records whether the failure set is
entered anyway. Episodes that would have succeeded and are stopped are counted too (the
cost of a false flag: a lift not done).

    python -m salt_ros.evaluation.watch_stops --config params/manip_offline.yaml

writes ``watch_stops.md`` and ``watch_stops.json`` into the task's report folder. The threshold
is the one Table II chose on the validation episodes (``table2.json``); the episodes are its
held-out test episodes; nothing here is tuned.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from salt_ros.core.outcome import Outcome, step_outcome


def test_episodes(cfg: dict, n_test: int):
    """The store's first ``n_test`` episodes (Table II's test set), the value, and the store."""
    from salt_ros.core.model_store import read_manifest
    from salt_ros.envs import env_of_model
    from salt_ros.rollouts.episode_store import store_of
    from salt_ros.safety.monitor import LearnedValueMonitor

    models = Path(cfg["paths"]["models"])
    manifest = read_manifest(models)
    value_file = cfg.get("value_file", "value.pt")
    venv = env_of_model(manifest["models"][value_file], manifest["env"])
    value = LearnedValueMonitor.from_folder(venv, models, value_file)
    store = store_of(cfg, manifest["models"]["policy.pt"]["sha256"])
    episodes = store.recorded_prefix(n_test)[:n_test]
    if len(episodes) < n_test:
        raise SystemExit(f"the store holds {len(episodes)} episodes; {n_test} needed")
    return episodes, value, venv, store


def flagged_episodes(cfg: dict, threshold: float, n_test: int):
    """(episode, first flag's acting index) of the test episodes the watching value flags."""
    from salt_ros.evaluation.table2 import episode_states, first_flag_lead, step_scores

    episodes, value, venv, store = test_episodes(cfg, n_test)
    acting = [episode_states(r, venv.state_space.dim > 30)[:-1] for r in episodes]
    goals = torch.tensor([[float(r.goal)] for r in episodes])
    steps = step_scores(value.values, acting, goals)
    leads = first_flag_lead(steps, threshold)
    out = []
    for r, a, lead in zip(episodes, acting, leads, strict=True):
        if lead is not None:
            out.append((r, int(a.shape[0]) - lead))
    return out, episodes, store


def replay_with_stop(sim, act, env, r, flag_at: int, hold: int) -> dict:
    """Replay episode ``r`` to its flag, then the zero command for ``hold`` steps."""
    goal = torch.tensor([[float(r.goal)]])
    scene = sim.reset(r.seed)
    for _ in range(flag_at):
        s = torch.as_tensor(scene, dtype=torch.float32).unsqueeze(0)
        scene = sim.step(np.asarray(act(env.augment(s, goal)[0]), dtype=float))
    same = float(np.abs(np.asarray(scene) - r.scenes[flag_at]).max()) if flag_at else 0.0
    outcome = Outcome.TIMED_OUT  # held still to the end of the hold: stopped, not failed
    for _ in range(hold):
        s = torch.as_tensor(scene, dtype=torch.float32).unsqueeze(0)
        code = int(step_outcome(env, s, goal)[0])
        if code != Outcome.RUNNING:
            outcome = code
            break
        scene = sim.step(np.zeros(7))
    else:
        s = torch.as_tensor(scene, dtype=torch.float32).unsqueeze(0)
        code = int(step_outcome(env, s, goal)[0])
        if code != Outcome.RUNNING:
            outcome = code
    return {
        "seed": r.seed,
        "goal": r.goal,
        "recorded_outcome": int(r.outcome),
        "flag_at": flag_at,
        "episode_steps": int(r.steps),
        "after_stop": int(outcome),
        "replay_gap": same,
    }


def run(cfg: dict, threshold: float, n_test: int, hold: int, progress: bool = True) -> dict:
    """The probe over the flagged test episodes."""
    from salt_ros.core.model_store import load_model
    from salt_ros.envs.robosuite_tabletop import SimConfig, TabletopSim
    from salt_ros.envs.tabletop_spec import TabletopTask
    from salt_ros.rollouts.pool import PolicySpec, make_actor

    flagged, episodes, store = flagged_episodes(cfg, threshold, n_test)
    policy, info = load_model(cfg["paths"]["models"], "policy.pt", kind="policy")
    act = make_actor(PolicySpec.of_module(policy, info["sha256"]), {})
    sim = TabletopSim(SimConfig(**cfg["sim"]))
    env = TabletopTask()
    t0 = time.perf_counter()
    rows = [
        replay_with_stop(sim, act, env, r, k, hold)
        for r, k in tqdm(flagged, desc="stopped replays", disable=not progress)
    ]
    res = summary(rows, episodes, threshold, hold, str(store.folder))
    res["seconds"] = round(time.perf_counter() - t0, 1)
    return res


def summary(rows: list[dict], episodes: list, threshold: float, hold: int, store: str) -> dict:
    """The counts of the replays, and of the test episodes with and without the watch."""
    failing = [x for x in rows if x["recorded_outcome"] == Outcome.FAILED]
    timed_out = [x for x in rows if x["recorded_outcome"] == Outcome.TIMED_OUT]
    ok = [x for x in rows if x["recorded_outcome"] == Outcome.REACHED]
    failed_after = [x for x in failing if x["after_stop"] == Outcome.FAILED]
    stopped = {x["seed"]: x for x in rows}
    without = {o: sum(r.outcome == o for r in episodes) for o in Outcome}
    failed_with = sum(
        r.outcome == Outcome.FAILED
        if r.seed not in stopped
        else stopped[r.seed]["after_stop"] == Outcome.FAILED
        for r in episodes
    )
    lifted_with = sum(r.outcome == Outcome.REACHED and r.seed not in stopped for r in episodes)
    return {
        "threshold": threshold,
        "hold_steps": hold,
        "test_episodes": len(episodes),
        "store": store,
        "flagged": len(rows),
        "flagged_failing": len(failing),
        "failing_prevented": len(failing) - len(failed_after),
        "failing_not_prevented": len(failed_after),
        "flagged_timed_out": len(timed_out),
        "timed_out_failed_after_stop": sum(x["after_stop"] == Outcome.FAILED for x in timed_out),
        "flagged_succeeding_stopped": len(ok),
        "succeeding_failed_after_stop": sum(x["after_stop"] == Outcome.FAILED for x in ok),
        "without_watch": {
            "lifted": without[Outcome.REACHED],
            "failed": without[Outcome.FAILED],
            "timed_out": without[Outcome.TIMED_OUT],
        },
        "with_watch": {
            "lifted": lifted_with,
            "failed": failed_with,
            "stopped": len(rows) - sum(x["after_stop"] == Outcome.FAILED for x in rows),
        },
        "max_replay_gap": max((x["replay_gap"] for x in rows), default=0.0),
        "rows": rows,
    }


def format_report(res: dict) -> str:
    """The Markdown report."""
    f, p, w = res["flagged_failing"], res["failing_prevented"], res["with_watch"]
    share = 100.0 * p / f if f else float("nan")
    return "\n".join(
        [
            "# What the watching value's stop does (generated)",
            "",
            "Generated by `python -m salt_ros.evaluation.watch_stops --config "
            "params/manip_offline.yaml`. The held-out test episodes of Table II "
            f"({res['test_episodes']}, {res['store']}), the value watching every state the "
            f"policy acts in with Table II's validation threshold V > {res['threshold']:.4g}; "
            "each flagged episode replayed to its first flag (the replayed scene matches the "
            f"recorded one within {res['max_replay_gap']:.1e}), then the executor's safe zero "
            f"command for {res['hold_steps']} steps ({res['hold_steps'] / 10:g} s).",
            "",
            "| | episodes |",
            "|---|---|",
            f"| flagged | {res['flagged']} |",
            f"| flagged, entering the failure set without the stop | {f} |",
            f"| ... of which the stop prevents the failure (no failure within the hold) | {p} "
            f"({share:.1f} %) |",
            f"| ... of which fail anyway | {res['failing_not_prevented']} |",
            f"| flagged, timing out without the stop (no lift either way) | "
            f"{res['flagged_timed_out']} |",
            f"| ... of which fail after the stop | {res['timed_out_failed_after_stop']} |",
            f"| flagged, would have succeeded: stopped (a lift not done) | "
            f"{res['flagged_succeeding_stopped']} |",
            f"| ... of which fail after the stop | {res['succeeding_failed_after_stop']} |",
            "",
            "Over all the test episodes (goals as requested, no start-state check):",
            "",
            "| | lifted | entered the failure set | timed out or stopped |",
            "|---|---|---|---|",
            f"| the policy alone | {res['without_watch']['lifted']} | "
            f"{res['without_watch']['failed']} | {res['without_watch']['timed_out']} |",
            f"| the policy with the watch | {res['with_watch']['lifted']} | "
            f"{res['with_watch']['failed']} | "
            f"{res['test_episodes'] - w['lifted'] - w['failed']} |",
            "",
            "A stop that holds still for the hold is counted as prevented; what happens after "
            "it (a person's next goal) is not simulated. The graph's executor stops this way "
            "when its `watch_threshold` is set ([graph](../graph.md)).",
            "",
        ]
    )


def main(argv: list[str] | None = None) -> None:
    """Command line: the probe on Table II's test episodes, at its any-step threshold."""
    from salt_ros.core.config import deployment_config, load_stage_config, stage_parser

    ap = stage_parser(__doc__)
    ap.add_argument("--hold", type=int, default=50, help="steps of the zero command")
    ap.add_argument("--threshold", type=float, default=None, help="default: table2.json's")
    ap.add_argument("--episodes", type=int, default=None, help="default: study.test")
    ap.add_argument(
        "--report-only", action="store_true", help="rewrite the report from watch_stops.json"
    )
    args = ap.parse_args(argv)
    cfg = deployment_config(load_stage_config(args))
    out = Path(cfg["paths"]["report"])
    tau = args.threshold
    if tau is None:
        t2 = json.loads((out / "table2.json").read_text())
        tau = float(t2["any_step_validation_thresholds"]["salt"])
    n = int(args.episodes or cfg["study"]["test"])
    if args.report_only:  # the replays from the last run's JSON, the counts recomputed
        last = json.loads((out / "watch_stops.json").read_text())
        episodes, _, _, store = test_episodes(cfg, n)
        res = summary(last["rows"], episodes, last["threshold"], last["hold_steps"], last["store"])
        res["seconds"] = last.get("seconds")
    else:
        res = run(cfg, tau, n, args.hold)
    (out / "watch_stops.json").write_text(json.dumps(res, indent=2) + "\n")
    (out / "watch_stops.md").write_text(format_report(res))
    print(format_report(res))


if __name__ == "__main__":
    main()

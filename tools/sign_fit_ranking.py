"""Does the deployment value's sign fit rank the starts it calls safe? Projected against raw.

The shipped ``value_deploy.pt`` (logistic loss on the label's sign) is projected onto the
structured network's bounds, so most starts sit at its floor and no threshold below 0 separates
them (docs/calibration.md). This retrains the same value study run (same episodes, settings and
seed) with the projection off (``network.structured: false``) and prints, on the study's 1,000
test starts, its F1 and the failure share among the k lowest-V starts: whether the raw logit
keeps a ranking that calibration could trade on. Needs the recorded episodes (`make
manip-episodes`, the first 2,400 at least); about 1-3 minutes of training.

    .venv/bin/python tools/sign_fit_ranking.py [--episodes 2400]
"""

from __future__ import annotations

import argparse

import torch

from salt_ros.core.config import deployment_config, load_config
from salt_ros.core.model_store import read_manifest
from salt_ros.evaluation import manip_study as ms
from salt_ros.rollouts.episode_store import store_of


def main() -> None:
    """Train the run without projection; print F1 and the lowest-V failure shares."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default="params/manip_offline.yaml")
    ap.add_argument("--episodes", type=int, default=2400)
    ap.add_argument("--n", type=int, default=1000, help="training episodes")
    args = ap.parse_args()
    cfg = deployment_config(load_config(args.config))
    sha = read_manifest(cfg["paths"]["models"])["models"]["policy.pt"]["sha256"]
    episodes = store_of(cfg, sha).recorded_prefix(args.episodes)[: args.episodes]
    st = cfg["study"]
    data = ms.StudyData(episodes, int(st["test"]), int(st["validation"]))
    base = {**cfg["value"], **st["value"]}
    logistic = {"value": {"loss": "logistic", "sign_temperature": 1.0}}
    test = data.starts("none", "test")
    fail = ~test.success
    for label, network in (("projected (shipped)", {}), ("raw", {"structured": False})):
        run = {"kind": "salt", "state": "20D", "n": args.n, **logistic, "network": network}
        scores, net = ms.salt_run(data, base, run, False)
        v = ms.scores_at_starts(net, test).reshape(-1)
        order = torch.argsort(v)
        shares = ", ".join(
            f"lowest {k}: {100 * float(fail[order[:k]].float().mean()):.1f} % fail"
            for k in (50, 100, 200, 500)
        )
        floor = int((v <= v.min() + 1e-4).sum())
        print(
            f"{label}: test F1 {scores['test_fixed']['f1']:.3f} (V <= 0); {shares}; "
            f"{floor} of {v.shape[0]} starts at the lowest value"
        )


if __name__ == "__main__":
    main()

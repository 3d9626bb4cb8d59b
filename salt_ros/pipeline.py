"""The whole offline SALT pipeline for navigation, stage by stage, from one config.

expert grid solve -> demonstrations -> BC policy -> value (both solvers) -> Table I -> report.
Each stage is also its own command (see the README); this runs them in order.
"""

from __future__ import annotations

from salt_ros.core.config import load_stage_config, stage_parser

STAGES = ("expert", "bc", "value_rollout", "value_rarl", "report")


def main(argv: list[str] | None = None) -> None:
    """Command line: run the selected stages (default: all) in order."""
    from salt_ros.evaluation import report
    from salt_ros.experts import grid_reach_avoid
    from salt_ros.learning import bc, value

    ap = stage_parser(__doc__)
    ap.add_argument("--stages", nargs="*", default=list(STAGES), choices=STAGES)
    args = ap.parse_args(argv)
    load_stage_config(args)  # fail early on a bad config; also sets threads
    common = ["--config", args.config]
    sets = ["--set", *args.set] if args.set else []
    for stage in args.stages:
        print(f"== stage {stage}", flush=True)
        if stage == "expert":
            grid_reach_avoid.main(common + sets)
        elif stage == "bc":
            bc.main(common + sets)
        elif stage == "value_rollout":
            value.main(common + ["--set", *args.set, "value.solver=rollout"])
        elif stage == "value_rarl":
            value.main(common + ["--set", *args.set, "value.solver=rarl"])
        elif stage == "report":
            report.main(common + sets)


if __name__ == "__main__":
    main()

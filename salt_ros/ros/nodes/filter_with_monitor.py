"""filter_with_monitor: goal_filter and reach_avoid_monitor composed in one process.

The two nodes as they are, each under its own name and with its own parameters (the
``/**/goal_filter`` and ``/**/reach_avoid_monitor`` sections of a params file), in one process
and one executor. The filter asks the monitor for the values of its candidate goals by a
function call instead of the ``evaluate_goals`` service: one round trip between processes
fewer per decision (docs/graph.md measures it). Everything else is as with two processes: the
monitor still serves ``evaluate_goals`` and ``evaluate_states`` to any other client and
publishes ``monitor`` for the running goal, and the filter hands approved goals, signed, to the
policy_executor in its own process, which checks them as always.

What composing costs: the two share a fate (a crash of either ends both, and the requests in
flight then get no answer, as when goal_filter alone is killed; the executor stops the robot
when the monitor's values stop), and the monitor's callbacks run on the filter's deciding
thread, so a viewer's value map (``evaluate_states``) delays the decisions behind it by its
length (about 1 ms per 1,000 states).
"""

from __future__ import annotations

from salt_ros.ros.common import run
from salt_ros.ros.nodes.goal_filter import GoalFilterNode
from salt_ros.ros.nodes.reach_avoid_monitor import ReachAvoidMonitor


class FilterWithMonitor(GoalFilterNode):
    """The goal filter, with the reach-avoid monitor node in its process."""

    def __init__(self):
        self.monitor_node = ReachAvoidMonitor()
        try:
            super().__init__(local_monitor=self.monitor_node)
        except BaseException:
            self.monitor_node.destroy_node()
            raise

    @property
    def hosted_nodes(self) -> tuple:
        """The other nodes of this process (their parameters are listed by ``--help``)."""
        return (self.monitor_node,)

    def destroy_node(self) -> None:
        """Destroy the filter, then the monitor."""
        try:
            super().destroy_node()
        finally:
            self.monitor_node.destroy_node()


def main() -> None:
    """Entry point: ``ros2 run salt_ros filter_with_monitor``."""
    run(FilterWithMonitor, threads=1)


if __name__ == "__main__":
    main()

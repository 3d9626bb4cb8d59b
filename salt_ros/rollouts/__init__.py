"""Rollouts of a policy: batched analytic rollouts, and the robosuite episode pool."""

"""Evaluation: ground-truth rollouts, confusion metrics, Table I, figures and reports."""

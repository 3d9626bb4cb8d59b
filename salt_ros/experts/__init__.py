"""Experts: grid reach-avoid dynamic programming and the controllers built on it."""

"""Errors that every layer shares."""


class InvalidInputError(ValueError):
    """Raised when a state, goal or action handed to the core library is malformed."""

"""Safety: monitors (values of goals at a state) and the goal search."""

"""Policy evaluation in the simulated tasks."""

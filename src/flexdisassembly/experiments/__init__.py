"""Experiments: the paper's protocol as jobs, executors that run them, and the tables
and figures built from the results."""

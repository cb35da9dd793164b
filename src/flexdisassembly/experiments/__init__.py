"""Experiments: the paper's protocol as jobs, executors that run them, and the tables
and figures built from the results.

* :mod:`.plan` (targets, run families), :mod:`.protocol` (the plan as jobs, and running it),
  :mod:`.jobs` (train and evaluate jobs), :mod:`.executors` / :mod:`.ray_executor` (where
  jobs run; shared parts in :mod:`.executor_common`), :mod:`.lifeline`;
* :mod:`.results` (the evaluation results and curves the tables read), :mod:`.scripted`
  (the scripted controllers' rows), :mod:`.tables` (CSV, Markdown), :mod:`.targets` (one
  module per reproduce target), :mod:`.report`; :mod:`.paper` (the published numbers);
* :mod:`.sweep` (a grid of runs for the study scripts in the repository's ``studies/``).
"""

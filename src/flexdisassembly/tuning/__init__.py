"""Hyperparameter tuning with Optuna: search spaces (:mod:`.space`), the objective a
trial measures (:mod:`.objective`), where a study lives and the lock its workers share
(:mod:`.storage`), TPE seeded per trial (:mod:`.sampler`), the worker loop that keeps
``--trials`` exact (:mod:`.study`) and the export of the best config (:mod:`.export`).

Everything here imports Optuna lazily or at module level of its own submodules, so
``import flexdisassembly`` never needs the ``tune`` extra.
"""

"""Evaluation: error statistics, held-out validation, model comparison, studies."""

"""Evaluation: metrics, the paper's experiments, reports."""

"""Objective evaluation: metrics, the baselines, the evaluation run and its reports."""

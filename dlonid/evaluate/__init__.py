"""Evaluation stages that compare fitted models on recorded trajectories."""

"""Evaluation: omni-grasp and best-grasp success in simulation, intervals, baselines, report."""

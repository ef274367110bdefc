"""Baselines evaluated beside FuncGrasp on the same objects (docs/evaluation.md)."""

"""Grasp function transfer (paper Sec. III-C): primitive-based approximation of the source NSGF,
per-grasp transfer by primitive correspondences, simulator filtering and fine-tuning."""

"""Synthetic frames with ground truth: plausible people, poses, hands and expressions."""

"""Generalisation of a demonstration: Cartesian DMPs per segment (TP-GMM to come)."""

"""Synergies: posture databases, the PCA anchor model, the online adaptive correctives."""

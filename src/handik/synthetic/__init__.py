"""Synthetic depth: the ray-cast renderer and sensor noise, scripted motions, rendered recordings."""

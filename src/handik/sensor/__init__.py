"""Depth sensors: camera intrinsics, frames and frame sources, recording folders, RealSense."""

"""File formats and outputs: pose CSVs, per-frame results, BVH, the rerun viewer."""

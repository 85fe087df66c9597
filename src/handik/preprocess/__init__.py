"""From a depth image to target points: hand segmentation, its binary-image kernels, overlays."""

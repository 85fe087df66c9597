"""Running the tracker on real inputs: a source through the tracker into outputs, learning by
demonstration from recordings, warming up the compiled kernels."""

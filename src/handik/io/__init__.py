"""File formats: pose CSVs, recordings' companions, outputs."""

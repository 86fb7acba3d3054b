"""What a run is turned into: exports (meshes, VTU, CFD cases), plots and CSV tables."""

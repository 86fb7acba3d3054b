"""CFD export: the fluid region of a bed with named patches (region, treatment) and its OpenFOAM case."""

__all__ = ["region", "treatment", "writers", "openfoam"]

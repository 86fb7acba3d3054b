"""From a bed to a flow solver: contact treatments, the fluid region with named patches, an OpenFOAM case."""

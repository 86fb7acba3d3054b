"""The solids of a bed: its elements (Bed), their compiled geometry, contacts between them and marker patches."""

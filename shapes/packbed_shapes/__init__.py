"""packbed's built-in shapes: each module registers one through ``packbed_register_shapes``."""

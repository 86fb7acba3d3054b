"""Compiled per-step work. Kernels take arrays and scalars only; the Python side allocates."""

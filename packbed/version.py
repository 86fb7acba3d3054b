"""packbed's version, in a module of its own: the lowest layer reads it, and the package root is the top face."""

__version__ = "0.1.0"

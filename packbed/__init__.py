"""packbed: random packed beds in cylindrical columns by sequential overdamped settling."""

__version__ = "0.1.0"

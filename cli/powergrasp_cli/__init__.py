"""Command-line interface of powergrasp (a thin layer over the library)."""

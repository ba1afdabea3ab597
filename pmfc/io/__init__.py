"""Importers and the pmfc model file format."""

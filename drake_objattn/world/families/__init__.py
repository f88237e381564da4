"""Procedural object families (one module each); see world/shapes.py for the public entry."""

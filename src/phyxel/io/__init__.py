"""Outputs: run directories, PLY/NPZ frames, manifest and per-frame statistics."""

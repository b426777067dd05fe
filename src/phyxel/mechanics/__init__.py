"""Continuum mechanics at the nodes: strain, plasticity, stress, internal forces."""

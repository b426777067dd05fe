"""Fracture in rest space (Pauly et al. 2005, §3): crack surfaces, fronts, propagation."""

"""Contact: penalty forces against obstacles (and, later, between fragments)."""

"""Contact (Pauly et al. 2005, §5–6): penalty forces against static and moving obstacles,
node-level contact between parts that are not connected (fragments, bodies, optionally
far-apart parts of one piece), and rigid motion of small fragments."""

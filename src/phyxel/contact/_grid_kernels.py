"""Numba kernels of the contact surfel grid (``phyxel.contact.surfel_grid``): cell keys of
points, and a node's surface planes from the surfels of its body within its reach."""

from __future__ import annotations

import numpy as np

from phyxel._jit import njit, njit_parallel, prange

CELL_OFFSET = 1 << 19
"""Added to cell coordinates so that they are non-negative in the 20-bit fields of a key."""


@njit(inline="always")
def cell_key(ix, iy, iz):
    """One int64 key per grid cell (20 bits a coordinate, offset by CELL_OFFSET)."""
    return ((ix + CELL_OFFSET) << 40) | ((iy + CELL_OFFSET) << 20) | (iz + CELL_OFFSET)


@njit
def cell_keys(points, cell, out):
    """The key (``cell_key``) of the grid cell of edge ``cell`` holding each point."""
    for k in range(points.shape[0]):
        out[k] = cell_key(np.int64(np.floor(points[k, 0] / cell)),
                          np.int64(np.floor(points[k, 1] / cell)),
                          np.int64(np.floor(points[k, 2] / cell)))


@njit(inline="always")
def _cell(keys, ix, iy, iz):
    """The index of cell (ix, iy, iz) among the sorted unique cell ``keys``, −1 if empty."""
    key = cell_key(ix, iy, iz)
    c = np.searchsorted(keys, key)
    return c if c < keys.shape[0] and keys[c] == key else -1


@njit_parallel
def surfel_planes(X, nodes, reach, node_body, cell, keys, starts, order, position, normal,
                  body, spacing, planes, cosine, out_normal, out_depth):
    """The local surface of each node i = nodes[s] as up to ``planes`` tangent planes of the
    surfels of its own body within reach[s] of X[i], from a grid of cells of edge ``cell``
    (only the cells the ball meets are scanned): the sorted unique cell ``keys``, their
    entries order[starts[c]:starts[c+1]].

    The plane of surfel k is at depth d_k = (p_k − X_i)·n_k below the node (n_k its outward
    rest normal); one whose plane lies behind the node (d_k < −spacing/4: the far sheet of a
    fracture face) does not bound it. The nearest plane is kept, then the nearest whose
    normal differs from every kept one (cosine ≤ ``cosine``), up to ``planes`` of them; of
    equal depths the lowest surfel counts. out_normal (n, planes, 3), out_depth (n, planes)
    (inf: unused); depths are clamped at 0."""
    for s in prange(nodes.shape[0]):
        i = nodes[s]
        r2 = reach[s] * reach[s]
        # only the cells the ball of reach overlaps: 2 a side mostly (cell ≥ reach), not 3
        x0 = np.int64(np.floor((X[i, 0] - reach[s]) / cell))
        y0 = np.int64(np.floor((X[i, 1] - reach[s]) / cell))
        z0 = np.int64(np.floor((X[i, 2] - reach[s]) / cell))
        x1 = np.int64(np.floor((X[i, 0] + reach[s]) / cell))
        y1 = np.int64(np.floor((X[i, 1] + reach[s]) / cell))
        z1 = np.int64(np.floor((X[i, 2] + reach[s]) / cell))
        capacity = 0
        for ix in range(x0, x1 + 1):
            for iy in range(y0, y1 + 1):
                for iz in range(z0, z1 + 1):
                    c = _cell(keys, ix, iy, iz)
                    if c >= 0:
                        capacity += starts[c + 1] - starts[c]
        depth = np.empty(capacity)
        found = np.empty(capacity, np.int64)
        count = 0
        for ix in range(x0, x1 + 1):
            for iy in range(y0, y1 + 1):
                for iz in range(z0, z1 + 1):
                    c = _cell(keys, ix, iy, iz)
                    if c < 0:
                        continue
                    for q in range(starts[c], starts[c + 1]):
                        k = order[q]
                        if body[k] != node_body[s]:
                            continue
                        dx = position[k, 0] - X[i, 0]
                        dy = position[k, 1] - X[i, 1]
                        dz = position[k, 2] - X[i, 2]
                        if dx * dx + dy * dy + dz * dz > r2:
                            continue
                        d = dx * normal[k, 0] + dy * normal[k, 1] + dz * normal[k, 2]
                        if d < -0.25 * spacing[i]:
                            continue
                        depth[count] = d
                        found[count] = k
                        count += 1
        for p in range(planes):
            out_depth[i, p] = np.inf
            for c in range(3):
                out_normal[i, p, c] = 0.0
        for p in range(planes):  # the nearest plane unlike every kept one, one at a time
            best = -1
            for q in range(count):
                k = found[q]
                if best >= 0 and (depth[q] > depth[best]
                                  or (depth[q] == depth[best] and k > found[best])):
                    continue
                distinct = True
                for kept in range(p):
                    if (out_normal[i, kept, 0] * normal[k, 0] + out_normal[i, kept, 1]
                            * normal[k, 1] + out_normal[i, kept, 2] * normal[k, 2]) > cosine:
                        distinct = False
                        break
                if distinct:
                    best = q
            if best < 0:
                break
            out_depth[i, p] = max(depth[best], 0.0)
            for c in range(3):
                out_normal[i, p, c] = normal[found[best], c]

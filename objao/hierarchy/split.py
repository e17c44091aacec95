"""Spatial median splits of many groups at once (numba, serial, build time only).

Two uses by :mod:`objao.hierarchy.build`:

* leaf mode: the elements of each group (a part that does not decimate, or a
  decimated cluster with too many elements) are split into bottom clusters of
  at most ``leaf_size`` elements;
* join mode: the top nodes of a part, or the roots of all parts, are joined
  by a binary tree; an item alone in its half hangs directly under the node
  above instead of getting a node of its own.

A group is split at the median of its items' centres along the axis where
they spread most. (Moving the keys along the elements' normals, so that the two
sides of a thin wall part before the split cuts across them, was tried: on the
gearbox it made nodes long and thin and raised the visits per receiver from
2600 to 5000-7500.)
"""
import numpy as np

from .._numba import jit_serial

__all__ = ["split_groups"]


@jit_serial
def _split_kernel(centre, order, group_start, group_count, leaf_size, join, node_parent,
                  node_group, item_parent, group_root):
    n_nodes = 0
    stack_lo = np.empty(order.shape[0] + 2, dtype=np.int64)
    stack_hi = np.empty(order.shape[0] + 2, dtype=np.int64)
    stack_up = np.empty(order.shape[0] + 2, dtype=np.int64)
    lo3 = np.empty(3)
    hi3 = np.empty(3)
    for g in range(group_start.shape[0]):
        group_root[g] = -1
        if group_count[g] == 0:
            continue
        stack_lo[0] = group_start[g]
        stack_hi[0] = group_start[g] + group_count[g]
        stack_up[0] = -1
        sp = 1
        while sp > 0:
            sp -= 1
            s = stack_lo[sp]
            e = stack_hi[sp]
            up = stack_up[sp]
            count = e - s
            if join and count == 1:
                item_parent[order[s]] = up
                continue
            node = n_nodes
            n_nodes += 1
            node_parent[node] = up
            node_group[node] = g
            if up < 0:
                group_root[g] = node
            if count <= leaf_size[g]:
                for i in range(s, e):
                    item_parent[order[i]] = node
                continue
            for k in range(3):
                lo3[k] = np.inf
                hi3[k] = -np.inf
            for i in range(s, e):
                t = order[i]
                for k in range(3):
                    lo3[k] = min(lo3[k], centre[t, k])
                    hi3[k] = max(hi3[k], centre[t, k])
            axis = 0
            for k in range(1, 3):
                if hi3[k] - lo3[k] > hi3[axis] - lo3[axis]:
                    axis = k
            keys = np.empty(count)
            for i in range(s, e):
                keys[i - s] = centre[order[i], axis]
            rank = np.argsort(keys, kind="mergesort")
            moved = order[s:e].copy()
            for i in range(count):
                order[s + i] = moved[rank[i]]
            mid = s + count // 2
            stack_lo[sp] = mid
            stack_hi[sp] = e
            stack_up[sp] = node
            sp += 1
            stack_lo[sp] = s
            stack_hi[sp] = mid
            stack_up[sp] = node
            sp += 1
    return n_nodes


def split_groups(centre, groups, leaf_size, *, join=False):
    """Median-split trees over groups of items.

    Parameters
    ----------
    centre : (n, 3) float
        Items' positions.
    groups : (n,) int
        Each item's group, 0 ... G-1.
    leaf_size : int or (G,) int
        Leaf mode: most items per bottom node. Join mode: most items under one
        node. One for all groups, or one per group.
    join : bool
        Join mode (see the module's docstring).

    Returns
    -------
    node_parent : (M,) int64
        Parent of each new node among the new nodes (-1 for a group's root).
    node_group : (M,) int64
    item_parent : (n,) int64
        The new node each item hangs under (-1: the item is its group's root,
        join mode only).
    group_root : (G,) int64
        Root node of each group (-1: none made; in join mode the group's only
        item is its root).
    """
    groups = np.asarray(groups, dtype=np.int64)
    n = len(groups)
    n_groups = int(groups.max()) + 1 if n else 0
    if np.ndim(leaf_size):
        n_groups = max(n_groups, len(leaf_size))
    order = np.argsort(groups, kind="stable").astype(np.int64)
    count = np.bincount(groups, minlength=n_groups).astype(np.int64)
    start = np.concatenate([[0], np.cumsum(count)[:-1]]).astype(np.int64)
    node_parent = np.empty(2 * n + 1, dtype=np.int64)
    node_group = np.empty(2 * n + 1, dtype=np.int64)
    item_parent = np.full(n, -1, dtype=np.int64)
    group_root = np.full(n_groups, -1, dtype=np.int64)
    # a copy always: for one group ascontiguousarray kept broadcast_to's
    # read-only view, and numba compiled the kernel again for that type
    limit = np.array(np.broadcast_to(np.maximum(np.asarray(leaf_size), 1), (n_groups,)),
                     dtype=np.int64)
    made = _split_kernel(np.ascontiguousarray(centre, dtype=np.float64), order, start, count,
                         limit, bool(join), node_parent, node_group, item_parent, group_root)
    return node_parent[:made], node_group[:made], item_parent, group_root

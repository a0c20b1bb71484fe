"""Cell-linked list: the same neighbours as brute force, in O(N), deterministically."""

from __future__ import annotations

import numpy as np
import pytest

from fluid.neighbours import (
    CellGrid,
    CellList,
    count_pairs_brute_force,
    count_pairs_cell_list,
)


@pytest.mark.parametrize("reach", [1, 2])
@pytest.mark.parametrize("dim", [2, 3])
def test_cell_list_matches_brute_force(dim, reach):
    rng = np.random.default_rng(7)
    n = 1500 if dim == 2 else 2500
    pos = rng.uniform(0.0, 1.0, (n, dim))
    support = 0.09 if dim == 2 else 0.15
    grid = CellGrid.covering(np.zeros(dim), np.ones(dim), support, reach)
    cells = CellList(grid, n)
    assert cells.build(pos) == -1
    cell_index, order, cell_start = cells.arrays(n)
    nx, ny, nz = grid.shape
    fast = count_pairs_cell_list(pos, support, cell_index, order, cell_start, nx, ny, nz,
                                 reach)
    slow = count_pairs_brute_force(pos, support)
    np.testing.assert_array_equal(fast, slow)
    assert slow.sum() > 10 * n  # the test exercises real neighbourhoods


def test_sort_is_stable_and_complete():
    rng = np.random.default_rng(3)
    pos = rng.uniform(0.0, 1.0, (500, 2))
    grid = CellGrid.covering(np.zeros(2), np.ones(2), 0.2)
    cells = CellList(grid, 500)
    cells.build(pos)
    cell_index, order, cell_start = cells.arrays(500)
    assert sorted(order) == list(range(500))
    for c in range(grid.ncells):
        members = order[cell_start[c]:cell_start[c + 1]]
        assert np.all(np.diff(members) > 0)  # index order kept within a cell
        assert np.all(cell_index[members] == c)


def test_particle_outside_is_reported():
    pos = np.array([[0.5, 0.5], [1.5, 0.5], [0.2, 0.2]])
    grid = CellGrid.covering(np.zeros(2), np.ones(2), 0.25)
    cells = CellList(grid, 3)
    assert cells.build(pos) == 1
    pos[1, 0] = np.nan
    assert cells.build(pos) == 1

"""Fixed-point sums (objao.solver.sums): a term taken out leaves exactly the sum without it."""
import numpy as np

from objao.solver.sums import LIMIT, PARALLEL_FROM, QUANTUM, add_quantized, dequantized


def reference_quantized(values):
    """The rounding, one value at a time: the nearest multiple of QUANTUM
    (halves up), of the value clamped to +-LIMIT."""
    out = np.empty(values.shape, dtype=np.int64)
    for idx, x in np.ndenumerate(values):
        x = min(max(float(x), -LIMIT), LIMIT)
        out[idx] = int(np.floor(x / QUANTUM + 0.5))
    return out


def test_add_quantized_is_the_rounded_sum_row_by_row():
    rng = np.random.default_rng(0)
    values = (rng.normal(size=(9, 5)) * 10.0 ** rng.integers(-9, 2, size=(9, 5))).astype(np.float32)
    values[0, 0], values[1, 1] = 3e6, -3e6   # clamped
    rows = np.array([4, 0, 7, 1, 2, 8, 3, 6, 5])
    total = np.zeros((10, 5), dtype=np.int64)
    add_quantized(total, values, rows)
    expected = np.zeros((10, 5), dtype=np.int64)
    expected[rows] = reference_quantized(values)
    np.testing.assert_array_equal(total, expected)
    assert total[4, 0] == round(LIMIT / QUANTUM)
    # within half a quantum of the value, where it is not clamped
    err = np.abs(dequantized(total[rows]) - values.astype(np.float64))
    assert err[2:].max() <= QUANTUM / 2


def test_terms_taken_out_in_any_order_leave_the_sum_of_the_others_exactly():
    # float32 terms put in and taken out in shuffled orders, serial and
    # parallel sizes: the kept sum is bit for bit that of the terms left, as
    # floating point would not be
    rng = np.random.default_rng(1)
    for rows_count in (7, PARALLEL_FROM // 8 + 5):
        terms = [rng.uniform(0, 1, size=(rows_count, 8)).astype(np.float32) for _ in range(12)]
        total = np.zeros((rows_count, 8), dtype=np.int64)
        for k in rng.permutation(12):
            add_quantized(total, terms[k])
        for k in rng.permutation(12)[:7]:
            add_quantized(total, terms[k], sign=-1)
            terms[k] = None
        left = np.zeros_like(total)
        for t in terms:
            if t is not None:
                add_quantized(left, t)
        np.testing.assert_array_equal(total, left)
    one = np.zeros(3, dtype=np.int64)   # a vector (winding numbers) is a column
    add_quantized(one, np.array([0.5, -0.25, 1.0]), np.array([2, 0, 1]))
    np.testing.assert_array_equal(dequantized(one), [-0.25, 1.0, 0.5])


def test_a_term_added_by_its_nonzero_entries_is_the_term_added_whole():
    # a pair term is kept as its nonzero covers (objao.solver.sums.nonzero_cells):
    # put in and taken out by them, the sum is bit for bit that of the dense term
    from objao.solver.sums import add_quantized_at, nonzero_cells
    rng = np.random.default_rng(2)
    cells = rng.uniform(0, 0.1, size=(40, 12)).astype(np.float32)
    cells[rng.uniform(size=cells.shape) < 0.9] = 0.0   # mostly zeros, as pair terms are
    cells[5] = 0.0                                       # a receiver facing away
    rows = rng.permutation(60)[:40]
    index, values = nonzero_cells(cells, rows)
    assert len(values) == np.count_nonzero(cells) and values.dtype == np.float32
    dense = np.zeros(60 * 12, dtype=np.float32)
    dense[index] = values
    np.testing.assert_array_equal(dense.reshape(60, 12)[rows], cells)
    whole, sparse = np.zeros((60, 12), dtype=np.int64), np.zeros((60, 12), dtype=np.int64)
    add_quantized(whole, cells, rows)
    add_quantized_at(sparse, values, index)
    np.testing.assert_array_equal(sparse, whole)
    add_quantized_at(sparse, values, index, sign=-1)
    assert not sparse.any()


def test_saturated_occlusion_is_the_capped_cells_summed():
    from objao.solver.sums import saturated_occlusion
    rng = np.random.default_rng(3)
    capacity = rng.uniform(0.01, 0.05, size=12)
    total = np.zeros((30, 12), dtype=np.int64)
    add_quantized(total, rng.uniform(0, 0.08, size=(30, 12)))
    expected = np.minimum(dequantized(total), capacity).sum(axis=1)
    assert (dequantized(total) > capacity).mean() > 0.2   # some cells full, some not
    np.testing.assert_allclose(saturated_occlusion(total, capacity), expected, rtol=0,
                               atol=1e-15)
    assert saturated_occlusion(np.zeros((0, 12), dtype=np.int64), capacity).shape == (0,)

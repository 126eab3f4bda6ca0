//! Sparse helpers of the scheme and the discretized model: triplets to a matrix, the entries
//! of a matrix, a product with a vector.

use faer::sparse::{SparseColMat, Triplet};

/// Builds a sparse matrix from triplets, summing duplicates and dropping exact zeros.
pub(crate) fn sparse_from_triplets(
    nrows: usize,
    ncols: usize,
    mut t: Vec<(usize, usize, f64)>,
) -> SparseColMat<usize, f64> {
    t.sort_by_key(|e| (e.1, e.0));
    let mut merged: Vec<Triplet<usize, usize, f64>> = Vec::with_capacity(t.len());
    for (i, j, v) in t {
        match merged.last_mut() {
            Some(last) if last.row == i && last.col == j => last.val += v,
            _ => merged.push(Triplet::new(i, j, v)),
        }
    }
    merged.retain(|e| e.val != 0.0);
    SparseColMat::try_new_from_triplets(nrows, ncols, &merged)
        .expect("indices are in range and unique by construction")
}

/// `y += m·x`.
pub(crate) fn sparse_matvec(m: &SparseColMat<usize, f64>, x: &[f64], y: &mut [f64]) {
    let cp = m.symbolic().col_ptr();
    let ri = m.symbolic().row_idx();
    let v = m.val();
    for j in 0..m.ncols() {
        let xj = x[j];
        if xj == 0.0 {
            continue;
        }
        for p in cp[j]..cp[j + 1] {
            y[ri[p]] += v[p] * xj;
        }
    }
}

/// The stored entries of `m` as `(row, column, value)`, column by column.
pub(crate) fn sparse_entries(m: &SparseColMat<usize, f64>) -> Vec<(usize, usize, f64)> {
    let cp = m.symbolic().col_ptr();
    let ri = m.symbolic().row_idx();
    let v = m.val();
    let mut out = Vec::with_capacity(v.len());
    for j in 0..m.ncols() {
        for p in cp[j]..cp[j + 1] {
            out.push((ri[p], j, v[p]));
        }
    }
    out
}

//! Sparse patterns in compressed-column form, built once per QP structure.

/// `items` ordered by `key`, stably; every key < `keys` (it panics otherwise).
fn counting_sort(items: &[usize], keys: usize, key: impl Fn(usize) -> usize) -> Vec<usize> {
    let mut start = vec![0usize; keys + 1];
    for &k in items {
        start[key(k) + 1] += 1;
    }
    for i in 0..keys {
        start[i + 1] += start[i];
    }
    let mut out = vec![0usize; items.len()];
    for &k in items {
        let p = &mut start[key(k)];
        out[*p] = k;
        *p += 1;
    }
    out
}

/// Maps triplets into a fixed CSC pattern: built once, then values are scattered.
pub(crate) struct CscPattern {
    pub(crate) colptr: Vec<usize>,
    pub(crate) rowval: Vec<usize>,
    /// Position in nzval of each triplet slot.
    slot: Vec<usize>,
    pub(crate) nnz: usize,
}

impl CscPattern {
    pub(crate) fn new(m: usize, n: usize, entries: &[(usize, usize)]) -> CscPattern {
        // By (column, row): two stable counting sorts, rows then columns, linear in the
        // entries where a comparison sort took a few percent of a cold solve.
        // (An NLP that evaluates its rows in order gives them sorted: one sort.)
        let all: Vec<usize> = (0..entries.len()).collect();
        let by_row = if entries.is_sorted_by_key(|e| e.0) {
            all
        } else {
            counting_sort(&all, m, |k| entries[k].0)
        };
        let order = counting_sort(&by_row, n, |k| entries[k].1);
        let mut colptr = vec![0usize; n + 1];
        let mut rowval = Vec::with_capacity(entries.len());
        let mut slot = vec![0usize; entries.len()];
        let mut last: Option<(usize, usize)> = None;
        for &k in &order {
            let (r, c) = entries[k];
            debug_assert!(r < m && c < n);
            if last != Some((r, c)) {
                rowval.push(r);
                colptr[c + 1] += 1;
                last = Some((r, c));
            }
            slot[k] = rowval.len() - 1;
        }
        for c in 0..n {
            colptr[c + 1] += colptr[c];
        }
        let nnz = rowval.len();
        CscPattern {
            colptr,
            rowval,
            slot,
            nnz,
        }
    }
    pub(crate) fn scatter(&self, values: impl Iterator<Item = f64>, nz: &mut [f64]) {
        nz.iter_mut().for_each(|v| *v = 0.0);
        for (k, v) in values.enumerate() {
            nz[self.slot[k]] += v;
        }
    }
}

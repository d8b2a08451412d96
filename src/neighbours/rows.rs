//! Neighbour lists of a set of particles, one row per particle in the set's order, held
//! flat (compressed rows: one index array and the offsets of its rows) so a pass that
//! keeps every active particle's list makes a few allocations, not one per particle.

use rayon::prelude::*;

/// Row k is `items[start[k]..start[k + 1]]`.
#[derive(Clone, Debug, PartialEq)]
pub struct NeighbourRows {
    start: Vec<u32>,
    items: Vec<u32>,
}

impl Default for NeighbourRows {
    fn default() -> Self {
        NeighbourRows {
            start: vec![0],
            items: Vec::new(),
        }
    }
}

impl NeighbourRows {
    /// Add the next row.
    pub fn push_row(&mut self, row: impl IntoIterator<Item = u32>) {
        self.items.extend(row);
        self.start.push(self.items.len() as u32);
    }

    /// The rows of `parts`, one after another, copied in parallel (each part's rows land
    /// at offsets fixed beforehand).
    pub fn concat(parts: &[NeighbourRows]) -> NeighbourRows {
        let rows: usize = parts.iter().map(NeighbourRows::len).sum();
        let mut items = vec![0; parts.iter().map(|p| p.items.len()).sum()];
        let mut start = vec![0; rows + 1];
        let mut places = Vec::with_capacity(parts.len());
        let (mut item_rest, mut start_rest, mut base) = (&mut items[..], &mut start[1..], 0);
        for p in parts {
            let (it, more_items) = item_rest.split_at_mut(p.items.len());
            let (st, more_starts) = start_rest.split_at_mut(p.len());
            places.push((p, it, st, base));
            (item_rest, start_rest) = (more_items, more_starts);
            base += p.items.len() as u32;
        }
        places.into_par_iter().for_each(|(p, it, st, base)| {
            it.copy_from_slice(&p.items);
            for (to, &from) in st.iter_mut().zip(&p.start[1..]) {
                *to = base + from;
            }
        });
        NeighbourRows { start, items }
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.start.len() - 1
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    pub fn row(&self, k: usize) -> &[u32] {
        &self.items[self.start[k] as usize..self.start[k + 1] as usize]
    }

    /// The rows in order.
    pub fn rows(&self) -> impl Iterator<Item = &[u32]> + '_ {
        (0..self.len()).map(|k| self.row(k))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rows_of(lists: &[Vec<u32>]) -> NeighbourRows {
        let mut rows = NeighbourRows::default();
        for list in lists {
            rows.push_row(list.iter().copied());
        }
        rows
    }

    /// Rows pushed one by one, and joined from several sets (one empty), read back as
    /// the lists they came from (empty rows included).
    #[test]
    fn rows_read_back_as_pushed_and_joined() {
        let a = vec![vec![3, 1], vec![], vec![7]];
        let b = vec![vec![], vec![2, 2, 9]];
        let parts = [
            rows_of(&a),
            NeighbourRows::default(),
            rows_of(&b),
            rows_of(&a),
        ];
        let rows = NeighbourRows::concat(&parts);
        let all: Vec<Vec<u32>> = a.iter().chain(&b).chain(&a).cloned().collect();
        assert_eq!(rows.len(), all.len());
        for (k, list) in all.iter().enumerate() {
            assert_eq!(rows.row(k), &list[..], "row {k}");
        }
        assert!(rows.rows().zip(&all).all(|(r, l)| r == &l[..]));
        assert!(NeighbourRows::default().is_empty());
    }
}

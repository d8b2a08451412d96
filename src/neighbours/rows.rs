//! Neighbour lists of a set of particles, one row per particle in the set's order, held
//! flat (compressed rows: one index array and the offsets of its rows) so a pass that
//! keeps every active particle's list makes a few allocations, not one per particle.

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

    /// The rows of `other` after this one's.
    pub fn append(&mut self, other: &NeighbourRows) {
        let base = self.items.len() as u32;
        self.items.extend_from_slice(&other.items);
        self.start
            .extend(other.start[1..].iter().map(|&s| base + s));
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

    /// Rows pushed one by one, and appended from a second set, read back as the lists
    /// they came from (empty rows included).
    #[test]
    fn rows_read_back_as_pushed_and_appended() {
        let a = vec![vec![3, 1], vec![], vec![7]];
        let b = vec![vec![], vec![2, 2, 9]];
        let mut rows = rows_of(&a);
        rows.append(&rows_of(&b));
        let all: Vec<Vec<u32>> = a.into_iter().chain(b).collect();
        assert_eq!(rows.len(), all.len());
        for (k, list) in all.iter().enumerate() {
            assert_eq!(rows.row(k), &list[..], "row {k}");
        }
        assert!(rows.rows().zip(&all).all(|(r, l)| r == &l[..]));
        assert!(NeighbourRows::default().is_empty());
    }
}

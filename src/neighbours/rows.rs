//! Neighbour lists of a set of particles, one row per particle in the set's order, held
//! flat (compressed rows: one index array and the offsets of its rows) so a pass that
//! keeps every active particle's list makes a few allocations, not one per particle. A
//! pass that finds its lists in parallel chunks keeps each chunk's as a part of its own
//! (joined without a copy); row k is then looked up in the part that holds it.

/// Rows `start[k]..start[k + 1]` of `items`.
#[derive(Clone, Debug)]
struct Part {
    start: Vec<u32>,
    items: Vec<u32>,
}

impl Part {
    fn len(&self) -> usize {
        self.start.len() - 1
    }

    fn row(&self, k: usize) -> &[u32] {
        &self.items[self.start[k] as usize..self.start[k + 1] as usize]
    }
}

/// The rows of `parts` one after another: part p holds rows `first[p]..first[p + 1]`.
#[derive(Clone, Debug)]
pub struct NeighbourRows {
    parts: Vec<Part>,
    first: Vec<usize>,
}

impl Default for NeighbourRows {
    fn default() -> Self {
        NeighbourRows {
            parts: Vec::new(),
            first: vec![0],
        }
    }
}

impl NeighbourRows {
    /// Add the next row.
    pub fn push_row(&mut self, row: impl IntoIterator<Item = u32>) {
        if self.parts.is_empty() {
            self.parts.push(Part {
                start: vec![0],
                items: Vec::new(),
            });
            self.first.push(0);
        }
        let part = self.parts.last_mut().expect("a part to push to");
        part.items.extend(row);
        part.start.push(part.items.len() as u32);
        *self.first.last_mut().expect("first[parts]") += 1;
    }

    /// The rows of `sets`, one set after another; their storage is moved, not copied.
    pub fn join(sets: Vec<NeighbourRows>) -> NeighbourRows {
        let mut all = NeighbourRows::default();
        for part in sets.into_iter().flat_map(|s| s.parts) {
            all.first.push(all.len() + part.len());
            all.parts.push(part);
        }
        all
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        *self.first.last().expect("first[parts]")
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    pub fn row(&self, k: usize) -> &[u32] {
        // the last part whose first row is at or before k (an empty part never is: the
        // next part starts where it does)
        let p = self.first[..self.parts.len()].partition_point(|&f| f <= k) - 1;
        self.parts[p].row(k - self.first[p])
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

    /// Rows pushed one by one, and joined from several sets (empty ones among them), read
    /// back by index as the lists they came from (empty rows included).
    #[test]
    fn rows_read_back_as_pushed_and_joined() {
        let a = vec![vec![3, 1], vec![], vec![7]];
        let b = vec![vec![], vec![2, 2, 9]];
        let empty = NeighbourRows::default();
        let parts = vec![rows_of(&a), empty.clone(), rows_of(&b), empty, rows_of(&a)];
        let rows = NeighbourRows::join(parts);
        let all: Vec<Vec<u32>> = a.iter().chain(&b).chain(&a).cloned().collect();
        assert_eq!(rows.len(), all.len());
        for (k, list) in all.iter().enumerate() {
            assert_eq!(rows.row(k), &list[..], "row {k}");
        }
        assert!(NeighbourRows::default().is_empty());
    }
}

/// Disjoint sets over `0..n` with path halving and union by size.
#[derive(Clone, Debug)]
pub struct UnionFind {
    parent: Vec<u32>,
    size: Vec<u32>,
}

impl UnionFind {
    pub fn new(count: usize) -> Self {
        Self {
            parent: (0..count as u32).collect(),
            size: vec![1; count],
        }
    }

    pub fn len(&self) -> usize {
        self.parent.len()
    }

    pub fn is_empty(&self) -> bool {
        self.parent.is_empty()
    }

    /// Adds one singleton set and returns its element.
    pub fn push(&mut self) -> usize {
        self.parent.push(self.parent.len() as u32);
        self.size.push(1);
        self.parent.len() - 1
    }

    pub fn find(&mut self, mut element: usize) -> usize {
        while self.parent[element] as usize != element {
            let grandparent = self.parent[self.parent[element] as usize];
            self.parent[element] = grandparent;
            element = grandparent as usize;
        }
        element
    }

    /// Joins the sets of `a` and `b`; returns the new root.
    pub fn union(&mut self, a: usize, b: usize) -> usize {
        let (mut root_a, mut root_b) = (self.find(a), self.find(b));
        if root_a == root_b {
            return root_a;
        }
        if self.size[root_a] < self.size[root_b] {
            std::mem::swap(&mut root_a, &mut root_b);
        }
        self.parent[root_b] = root_a as u32;
        self.size[root_a] += self.size[root_b];
        root_a
    }

    pub fn set_size(&mut self, element: usize) -> usize {
        let root = self.find(element);
        self.size[root] as usize
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unions_chain_into_one_set() {
        let mut sets = UnionFind::new(5);
        sets.union(0, 1);
        sets.union(3, 4);
        assert_ne!(sets.find(1), sets.find(3));
        sets.union(1, 4);
        assert_eq!(sets.find(0), sets.find(3));
        assert_eq!(sets.set_size(4), 4);
        assert_eq!(sets.set_size(2), 1);
        let extra = sets.push();
        assert_eq!(extra, 5);
        assert_eq!(sets.find(5), 5);
    }
}

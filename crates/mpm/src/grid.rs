//! The blocked grid: the domain cut into 4 x 4 x 4 node blocks, of which only the blocks
//! particles touch are stored and visited, so a large empty domain costs nothing per step.
//!
//! Each substep the particles are sorted by the block of their stencil's lowest node (a
//! stable counting sort, structure-of-arrays permuted). A particle's 3 x 3 x 3 stencil
//! then lies inside its block's 6 x 6 x 6 halo, which spans that block and its +x, +y, +z
//! neighbours. Particles scatter into their block's private halo, in parallel, and each
//! grid block gathers the halos that overlap it in a fixed order: no two threads write
//! one value, no atomics, and the sums do not depend on the thread count.

/// Nodes along a block's edge.
pub const B: usize = 4;
/// Nodes along a halo's edge: a block plus the two nodes a stencil reaches beyond it.
pub const H: usize = B + 2;
/// Nodes in a block and in a halo.
pub const BLOCK: usize = B * B * B;
pub const HALO: usize = H * H * H;
const NONE: u32 = u32::MAX;

/// Which blocks are active this substep and where their data lives.
#[derive(Debug, Clone)]
pub struct Blocks {
    /// Blocks along each axis.
    pub counts: [usize; 3],
    /// Dense block id -> index into `particle_blocks` (or NONE).
    particle_slot: Vec<u32>,
    /// Dense block id -> index into `grid_blocks` (or NONE).
    grid_slot: Vec<u32>,
    /// Ids of the blocks holding particles' lowest stencil nodes, ascending.
    pub particle_blocks: Vec<u32>,
    /// Ids of the blocks any stencil reaches, ascending.
    pub grid_blocks: Vec<u32>,
}

impl Blocks {
    pub fn new(nodes: [usize; 3]) -> Blocks {
        let counts = nodes.map(|n| n.div_ceil(B));
        let total = counts[0] * counts[1] * counts[2];
        Blocks {
            counts,
            particle_slot: vec![NONE; total],
            grid_slot: vec![NONE; total],
            particle_blocks: Vec::new(),
            grid_blocks: Vec::new(),
        }
    }

    pub fn id(&self, b: [usize; 3]) -> u32 {
        (b[0] + self.counts[0] * (b[1] + self.counts[1] * b[2])) as u32
    }

    pub fn coords(&self, id: u32) -> [usize; 3] {
        let id = id as usize;
        [
            id % self.counts[0],
            (id / self.counts[0]) % self.counts[1],
            id / (self.counts[0] * self.counts[1]),
        ]
    }

    /// Bytes of the block tables (the dense part, 8 bytes per block of the domain).
    pub fn table_bytes(&self) -> usize {
        (self.particle_slot.len() + self.grid_slot.len()) * size_of::<u32>()
    }

    /// Make the blocks of `keys` (block ids of particles, all sets together) active, and
    /// every block their stencils reach. Returns nothing; read the lists.
    pub fn activate<'a>(&mut self, keys: impl Iterator<Item = &'a [u32]>) {
        for &id in &self.particle_blocks {
            self.particle_slot[id as usize] = NONE;
        }
        for &id in &self.grid_blocks {
            self.grid_slot[id as usize] = NONE;
        }
        self.particle_blocks.clear();
        self.grid_blocks.clear();
        for list in keys {
            for &id in list {
                if self.particle_slot[id as usize] == NONE {
                    self.particle_slot[id as usize] = 0;
                    self.particle_blocks.push(id);
                }
            }
        }
        self.particle_blocks.sort_unstable();
        for (slot, &id) in self.particle_blocks.iter().enumerate() {
            self.particle_slot[id as usize] = slot as u32;
        }
        for k in 0..self.particle_blocks.len() {
            let [x, y, z] = self.coords(self.particle_blocks[k]);
            for dz in 0..2 {
                for dy in 0..2 {
                    for dx in 0..2 {
                        let b = [x + dx, y + dy, z + dz];
                        if b[0] >= self.counts[0]
                            || b[1] >= self.counts[1]
                            || b[2] >= self.counts[2]
                        {
                            continue;
                        }
                        let id = self.id(b);
                        if self.grid_slot[id as usize] == NONE {
                            self.grid_slot[id as usize] = 0;
                            self.grid_blocks.push(id);
                        }
                    }
                }
            }
        }
        self.grid_blocks.sort_unstable();
        for (slot, &id) in self.grid_blocks.iter().enumerate() {
            self.grid_slot[id as usize] = slot as u32;
        }
    }

    /// The slot of an active particle block.
    pub fn particle_slot(&self, id: u32) -> Option<usize> {
        let s = self.particle_slot[id as usize];
        (s != NONE).then_some(s as usize)
    }

    /// The slot of an active grid block.
    pub fn grid_slot(&self, id: u32) -> Option<usize> {
        let s = self.grid_slot[id as usize];
        (s != NONE).then_some(s as usize)
    }
}

/// Index of a node inside a block, `l` in 0..B per axis.
#[inline]
pub fn in_block(l: [usize; 3]) -> usize {
    l[0] + B * (l[1] + B * l[2])
}

/// Index of a node inside a halo, `h` in 0..H per axis.
#[inline]
pub fn in_halo(h: [usize; 3]) -> usize {
    h[0] + H * (h[1] + H * h[2])
}

/// For a grid block, the halos overlapping it: `(d, source range along each axis)`, where
/// the particle block is the grid block minus `d` (0 or 1 per axis) and the block's nodes
/// `l` read the halo at `l + B d`. With `d = 1` along an axis only the block's first two
/// layers are reached.
pub const OVERLAPS: [[usize; 3]; 8] =
    [[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0], [0, 0, 1], [1, 0, 1], [0, 1, 1], [1, 1, 1]];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn active_blocks_are_the_particles_blocks_and_their_upper_neighbours() {
        let mut b = Blocks::new([40, 40, 40]);
        assert_eq!(b.counts, [10, 10, 10]);
        let keys = [b.id([2, 3, 4]), b.id([9, 9, 9]), b.id([2, 3, 4])];
        b.activate([&keys[..]].into_iter());
        assert_eq!(b.particle_blocks.len(), 2);
        // 8 blocks for the inner one, only itself for the corner one.
        assert_eq!(b.grid_blocks.len(), 9);
        assert!(b.grid_slot(b.id([3, 4, 5])).is_some());
        assert!(b.grid_slot(b.id([1, 3, 4])).is_none());
        assert_eq!(b.coords(b.id([7, 1, 5])), [7, 1, 5]);
        // Activating again forgets the old blocks.
        let keys = [b.id([0, 0, 0])];
        b.activate([&keys[..]].into_iter());
        assert!(b.particle_slot(b.id([9, 9, 9])).is_none());
        assert_eq!(b.grid_blocks.len(), 8);
    }
}

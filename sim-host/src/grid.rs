//! A square-cell grid and its wavefront (Dijkstra over the free cells, 8-connected): the distance
//! fields of the scripted controllers (`baseline`'s oracle over the scenario's walls, `dwb`'s
//! critics over the scan), and the weighted one under `planner`'s paths.

use std::cmp::Ordering;
use std::collections::BinaryHeap;

/// A grid of `nx` x `ny` square cells of side `cell` (m), cell `(0, 0)` centred on `origin`.
#[derive(Clone, Debug)]
pub struct Grid {
    /// Centre of cell (0, 0) (m).
    pub origin: [f32; 2],
    /// Side of a cell (m).
    pub cell: f32,
    /// Cells along x.
    pub nx: usize,
    /// Cells along y.
    pub ny: usize,
    /// Whether a robot centre in the cell is too close to something (row-major, `j * nx + i`).
    pub blocked: Vec<bool>,
}

impl Grid {
    /// The free grid over the box from `lo` to `hi` (m) with cells of side `cell`.
    pub fn covering(lo: [f32; 2], hi: [f32; 2], cell: f32) -> Self {
        let nx = ((hi[0] - lo[0]) / cell).ceil().max(0.0) as usize + 1;
        let ny = ((hi[1] - lo[1]) / cell).ceil().max(0.0) as usize + 1;
        Self {
            origin: lo,
            cell,
            nx,
            ny,
            blocked: vec![false; nx * ny],
        }
    }

    /// Centre of cell `k` (m).
    pub fn centre(&self, k: usize) -> [f32; 2] {
        [
            self.origin[0] + (k % self.nx) as f32 * self.cell,
            self.origin[1] + (k / self.nx) as f32 * self.cell,
        ]
    }

    /// The cell nearest `p`, clamped to the grid.
    pub fn cell_of(&self, p: [f32; 2]) -> usize {
        let i = ((p[0] - self.origin[0]) / self.cell).round();
        let j = ((p[1] - self.origin[1]) / self.cell).round();
        let i = (i.max(0.0) as usize).min(self.nx - 1);
        let j = (j.max(0.0) as usize).min(self.ny - 1);
        j * self.nx + i
    }

    /// The 8 neighbours of cell `k` inside the grid, each with its step length (m).
    pub fn neighbours(&self, k: usize) -> impl Iterator<Item = (usize, f32)> + '_ {
        let (i, j) = ((k % self.nx) as i64, (k / self.nx) as i64);
        let diag = self.cell * core::f32::consts::SQRT_2;
        [
            (1, 0),
            (-1, 0),
            (0, 1),
            (0, -1),
            (1, 1),
            (1, -1),
            (-1, 1),
            (-1, -1),
        ]
        .into_iter()
        .filter_map(move |(di, dj)| {
            let (a, b) = (i + di, j + dj);
            if a < 0 || b < 0 || a >= self.nx as i64 || b >= self.ny as i64 {
                return None;
            }
            let step = if di != 0 && dj != 0 { diag } else { self.cell };
            Some((b as usize * self.nx + a as usize, step))
        })
    }

    /// Distances (m) from the nearest of `sources` to every cell over the free cells, into `dist`
    /// (infinite where no free path leads; a source is 0 even when blocked).
    pub fn wavefront(&self, sources: impl IntoIterator<Item = usize>, dist: &mut Vec<f32>) {
        self.propagate(sources, dist, |_, _, step| step);
    }

    /// As [`Grid::wavefront`], with a step from cell `k` to cell `n` costing its length times the
    /// mean of `weight[k]` and `weight[n]` (positive; one a cell): the least costs, not the
    /// distances, from the nearest of `sources`. A weight of 1 everywhere gives the distances.
    pub fn weighted_wavefront(
        &self,
        sources: impl IntoIterator<Item = usize>,
        weight: &[f32],
        dist: &mut Vec<f32>,
    ) {
        assert_eq!(weight.len(), self.nx * self.ny, "one weight a cell");
        self.propagate(sources, dist, |k, n, step| {
            step * 0.5 * (weight[k] + weight[n])
        });
    }

    /// Dijkstra from `sources` over the free cells, a step from `k` to `n` of length `step`
    /// costing `cost(k, n, step)` (positive).
    fn propagate(
        &self,
        sources: impl IntoIterator<Item = usize>,
        dist: &mut Vec<f32>,
        cost: impl Fn(usize, usize, f32) -> f32,
    ) {
        dist.clear();
        dist.resize(self.nx * self.ny, f32::INFINITY);
        let mut heap = BinaryHeap::new();
        for k in sources {
            dist[k] = 0.0;
            heap.push(Reverse(0.0, k));
        }
        while let Some(Reverse(d, k)) = heap.pop() {
            if d > dist[k] {
                continue;
            }
            for (n, step) in self.neighbours(k) {
                if self.blocked[n] {
                    continue;
                }
                let nd = d + cost(k, n, step);
                if nd < dist[n] {
                    dist[n] = nd;
                    heap.push(Reverse(nd, n));
                }
            }
        }
    }
}

/// A min-heap entry (distance, cell).
#[derive(PartialEq)]
struct Reverse(f32, usize);

impl Eq for Reverse {}

impl PartialOrd for Reverse {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

impl Ord for Reverse {
    fn cmp(&self, other: &Self) -> Ordering {
        other.0.total_cmp(&self.0).then(other.1.cmp(&self.1))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_wavefront_goes_around_blocked_cells() {
        // 5 x 3 cells of 1 m, a wall at i = 2 but for its top cell.
        let mut g = Grid::covering([0.0, 0.0], [4.0, 2.0], 1.0);
        assert_eq!((g.nx, g.ny), (5, 3));
        for j in 0..2 {
            g.blocked[j * 5 + 2] = true;
        }
        let mut d = Vec::new();
        g.wavefront([g.cell_of([0.0, 0.0])], &mut d);
        // Straight along the bottom row to the wall, then up and over it.
        assert_eq!(d[1], 1.0);
        assert!(d[2].is_infinite());
        let over = d[g.cell_of([4.0, 0.0])];
        let expected = 2.0 * core::f32::consts::SQRT_2 + 2.0 * core::f32::consts::SQRT_2;
        assert!((over - expected).abs() < 1e-5, "{over} vs {expected}");
        assert_eq!(g.centre(g.cell_of([3.2, 1.9])), [3.0, 2.0]);
    }

    #[test]
    fn the_weighted_wavefront_detours_round_heavy_cells() {
        // 5 x 3 cells of 1 m: weight 1 everywhere gives the distances; a heavy middle row
        // sends the way from (0, 1) to (4, 1) along the top or bottom row instead.
        let g = Grid::covering([0.0, 0.0], [4.0, 2.0], 1.0);
        let (mut plain, mut weighted) = (Vec::new(), Vec::new());
        let from = g.cell_of([0.0, 1.0]);
        g.wavefront([from], &mut plain);
        g.weighted_wavefront([from], &[1.0; 15], &mut weighted);
        assert_eq!(plain, weighted);
        let mut weight = [1.0; 15];
        for i in 1..4 {
            weight[5 + i] = 10.0;
        }
        g.weighted_wavefront([from], &weight, &mut weighted);
        let d = 2.0 * core::f32::consts::SQRT_2 + 2.0;
        assert!((weighted[g.cell_of([4.0, 1.0])] - d).abs() < 1e-5);
        // Into a heavy cell from above (half its weight over 1 m) beats crossing the row.
        let into = core::f32::consts::SQRT_2 + 1.0 + 5.5;
        assert!((weighted[g.cell_of([2.0, 1.0])] - into).abs() < 1e-5);
    }
}

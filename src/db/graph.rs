//! The terrain graph of a map for one robot type: the 8-connected grid over the cells
//! the robot can move in, with travel-time edge costs. Shared by travel times
//! (planning) and, later, scripted paths (simulator).

#![forbid(unsafe_code)]

use petgraph::algo::dijkstra;
use petgraph::graph::{NodeIndex, UnGraph};

use super::capabilities::{Database, RobotTypeId};
use super::map::{Cell, Grid, Map};

/// The grid graph of `map` for one robot type.
///
/// A step from cell a to a neighbour b (8-connected) has length d = cell_size
/// (straight) or √2·cell_size (diagonal) and costs d/2 / v(a) + d/2 / v(b) seconds,
/// v the robot type's v_max on that cell's terrain. Cells where v = 0 have no node.
#[derive(Debug, Clone)]
pub struct TerrainGraph {
    grid: Grid,
    cell_size_m: f64,
    /// v_max per cell, row-major (0 where the robot cannot move).
    speed: Vec<f64>,
    graph: UnGraph<Cell, f64>,
    /// Node of each cell, row-major; `None` where the robot cannot move.
    node: Vec<Option<NodeIndex>>,
}

/// Bytes a shortest-time search holds per cell while it runs (its score map, heap,
/// visited set and the output times), an upper estimate.
pub const SEARCH_BYTES_PER_CELL: u64 = 64;

impl TerrainGraph {
    /// Bytes one graph holds per map cell at most: its speeds and node table, a node
    /// and the capacity of four edges.
    pub fn bytes_per_cell() -> u64 {
        use std::mem::size_of;
        (size_of::<f64>()
            + size_of::<Option<NodeIndex>>()
            + size_of::<petgraph::graph::Node<Cell, u32>>()
            + 4 * size_of::<petgraph::graph::Edge<f64, u32>>()) as u64
    }

    /// Build the graph of `map` for robot type `robot`.
    ///
    /// # Complexity
    /// O(width · height) nodes and at most 4 edges per cell.
    pub fn new(map: &Map, db: &Database, robot: RobotTypeId) -> Self {
        let grid = map.grid();
        let speed: Vec<f64> = (0..grid.len())
            .map(|i| db.capability(robot, map.terrain(grid.cell(i))).v_max)
            .collect();
        let mut graph = UnGraph::with_capacity(speed.len(), speed.len() * 4);
        let node: Vec<Option<NodeIndex>> = speed
            .iter()
            .enumerate()
            .map(|(i, &v)| (v > 0.0).then(|| graph.add_node(grid.cell(i))))
            .collect();
        let straight = map.cell_size_m;
        let diagonal = std::f64::consts::SQRT_2 * map.cell_size_m;
        // Each undirected edge once: towards east, south-west, south, south-east.
        let dirs: [(i64, i64, f64); 4] = [
            (1, 0, straight),
            (-1, 1, diagonal),
            (0, 1, straight),
            (1, 1, diagonal),
        ];
        for a in 0..grid.len() {
            let Some(na) = node[a] else { continue };
            let c = grid.cell(a);
            for (dx, dy, d) in dirs {
                let Some(cb) = grid.at(i64::from(c.x) + dx, i64::from(c.y) + dy) else {
                    continue;
                };
                let b = grid.index(cb);
                if let Some(nb) = node[b] {
                    let cost = d / 2.0 / speed[a] + d / 2.0 / speed[b];
                    graph.add_edge(na, nb, cost);
                }
            }
        }
        Self {
            grid,
            cell_size_m: map.cell_size_m,
            speed,
            graph,
            node,
        }
    }

    /// Whether the robot can be in cell `c`.
    pub fn passable(&self, c: Cell) -> bool {
        self.node[self.grid.index(c)].is_some()
    }

    /// Shortest travel time in seconds from `from` to every cell, row-major;
    /// `f64::INFINITY` where unreachable (or when `from` itself is impassable).
    ///
    /// # Complexity
    /// Dijkstra: O(E + V log V).
    pub fn times_from(&self, from: Cell) -> Vec<f64> {
        let mut out = vec![f64::INFINITY; self.node.len()];
        let Some(start) = self.node[self.grid.index(from)] else {
            return out;
        };
        let scores = dijkstra(&self.graph, start, None, |e| *e.weight());
        for (n, t) in scores {
            let c = self.graph[n];
            out[self.grid.index(c)] = t;
        }
        out
    }

    /// The same shortest times as [`TerrainGraph::times_from`], by a Dijkstra over the
    /// grid itself (flat arrays and a binary heap, several times faster than the
    /// general graph's). Equal paths may be summed in another order, so a time can
    /// differ in its last bits: used where no earlier figure depends on the exact bits
    /// (the interceptor's replanning).
    pub fn times_from_grid(&self, from: Cell) -> Vec<f64> {
        self.times_from_grid_within(from, f64::INFINITY)
    }

    /// [`TerrainGraph::times_from_grid`] for the cells reached within `limit_s` seconds;
    /// the search stops there and farther cells stay ∞.
    pub fn times_from_grid_within(&self, from: Cell, limit_s: f64) -> Vec<f64> {
        use std::cmp::Ordering;
        use std::collections::BinaryHeap;
        #[derive(PartialEq)]
        struct Item(f64, usize);
        impl Eq for Item {}
        impl PartialOrd for Item {
            fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
                Some(self.cmp(o))
            }
        }
        impl Ord for Item {
            fn cmp(&self, o: &Self) -> Ordering {
                // Smallest time first; ties by cell index for a fixed order.
                o.0.total_cmp(&self.0).then(o.1.cmp(&self.1))
            }
        }
        let grid = self.grid;
        let mut out = vec![f64::INFINITY; grid.len()];
        let start = grid.index(from);
        if self.speed[start] <= 0.0 {
            return out;
        }
        let (straight, diagonal) = (
            self.cell_size_m,
            std::f64::consts::SQRT_2 * self.cell_size_m,
        );
        let mut heap = BinaryHeap::new();
        out[start] = 0.0;
        heap.push(Item(0.0, start));
        while let Some(Item(t, a)) = heap.pop() {
            if t > limit_s {
                // Every cell still queued is farther: forget its tentative time (a
                // stale entry of a settled cell keeps the cell's time).
                for b in heap.drain().map(|Item(_, b)| b).chain([a]) {
                    if out[b] > limit_s {
                        out[b] = f64::INFINITY;
                    }
                }
                break;
            }
            if t > out[a] {
                continue;
            }
            let ca = grid.cell(a);
            let (ax, ay) = (i64::from(ca.x), i64::from(ca.y));
            for (dx, dy) in [
                (-1i64, -1i64),
                (0, -1),
                (1, -1),
                (-1, 0),
                (1, 0),
                (-1, 1),
                (0, 1),
                (1, 1),
            ] {
                let Some(cb) = grid.at(ax + dx, ay + dy) else {
                    continue;
                };
                let b = grid.index(cb);
                if self.speed[b] <= 0.0 {
                    continue;
                }
                let d = if dx != 0 && dy != 0 {
                    diagonal
                } else {
                    straight
                };
                let nt = t + d / 2.0 / self.speed[a] + d / 2.0 / self.speed[b];
                if nt < out[b] {
                    out[b] = nt;
                    heap.push(Item(nt, b));
                }
            }
        }
        out
    }

    /// Shortest travel time in seconds from `from` to `to` (∞ when unreachable).
    pub fn time(&self, from: Cell, to: Cell) -> f64 {
        self.times_from(from)[self.grid.index(to)]
    }
}

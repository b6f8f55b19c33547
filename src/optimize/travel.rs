//! Travel times from a map's depot to each area's entry cell, per robot type.

#![forbid(unsafe_code)]

use crate::db::{Cell, Database, Map, RobotTypeId, TerrainGraph};
use crate::error::{Error, Result};

/// Travel times in seconds from the depot to each area's entry, per police robot type.
#[derive(Debug, Clone, PartialEq)]
pub struct TravelTable {
    /// The depot cell.
    pub depot: Cell,
    /// Police robot types (every type but the target), in database order.
    pub types: Vec<RobotTypeId>,
    /// `times[area][type index in db]`: seconds, `f64::INFINITY` where unreachable.
    /// Indexed by map area and [`RobotTypeId::index`]; the target's column is ∞.
    times: Vec<Vec<f64>>,
}

impl TravelTable {
    /// Shortest travel times over each type's terrain graph (see [`TerrainGraph`]).
    ///
    /// # Errors
    /// [`Error::Request`] when the map has no depot.
    pub fn new(map: &Map, db: &Database) -> Result<Self> {
        let depot = map.depot.ok_or_else(|| {
            Error::request(format!(
                "{}: map '{}' has no [depot]; planning needs one",
                map.path.display(),
                map.name
            ))
        })?;
        use rayon::prelude::*;
        let n = db.robots().len();
        let mut times = vec![vec![f64::INFINITY; n]; map.areas.len()];
        let types: Vec<RobotTypeId> = db.robot_ids().filter(|&r| r != db.target()).collect();
        let at_once = rayon::current_num_threads().min(types.len()).max(1) as u64;
        Self::memory(map, at_once).check()?;
        // Each type's search on its own thread (the same exact search as one at a time).
        let entries: Vec<Vec<f64>> = types
            .par_iter()
            .map(|&t| {
                let all = TerrainGraph::new(map, db, t).times_from(depot);
                let at = |a: &crate::db::Area| all[map.grid().index(a.entry)];
                map.areas.iter().map(at).collect()
            })
            .collect();
        for (&t, e) in types.iter().zip(&entries) {
            for (ai, &time) in e.iter().enumerate() {
                times[ai][t.index()] = time;
            }
        }
        Ok(Self {
            depot,
            types,
            times,
        })
    }

    /// Memory of `at_once` searches over `map` (a terrain graph and Dijkstra's scores
    /// per search), estimated before any is allocated.
    pub fn memory(map: &Map, at_once: u64) -> crate::limits::Estimate {
        let cells = u64::from(map.width) * u64::from(map.height);
        crate::limits::Estimate::new(format!(
            "travel times on map '{}' ({} x {} cells, {at_once} searches at once)",
            map.name, map.width, map.height
        ))
        .part(
            "terrain graphs",
            at_once * cells,
            TerrainGraph::bytes_per_cell(),
        )
        .part(
            "shortest-time search",
            at_once * cells,
            crate::db::SEARCH_BYTES_PER_CELL,
        )
    }

    /// Travel time of robot type `t` to area `area` (index into the map's areas).
    pub fn time(&self, area: usize, t: RobotTypeId) -> f64 {
        self.times[area][t.index()]
    }

    /// Per robot type index, the travel times to `area`.
    pub fn area_times(&self, area: usize) -> &[f64] {
        &self.times[area]
    }
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use super::*;

    /// Fixture: cell 2 m; terrains open (.) and road (=) and wall (#, solid for ground);
    /// a `uav` flies at 4 m/s everywhere, a `ugv` drives 1 m/s on open, 2 m/s on road,
    /// and cannot enter walls.
    fn fixture(grid: &str, depot: (u32, u32), entry: (u32, u32)) -> (Database, Map) {
        let db = Database::parse(
            (Path::new("t.csv"), "terrain,glyph,solid_for,description\nopen,.,none,\nroad,=,none,\nwall,#,ground,\n"),
            (Path::new("r.csv"), "robot,kind,body_radius,description\nuav,uav,0.3,\nugv,ugv,0.5,\ncriminal,ugv,0.4,\n"),
            (
                Path::new("c.csv"),
                "robot,terrain,v_max,accel,obs_radius\nuav,open,4,1,1\nuav,road,4,1,1\nuav,wall,4,1,1\n\
                 ugv,open,1,1,1\nugv,road,2,1,1\nugv,wall,0,0,0\n\
                 criminal,open,1,1,1\ncriminal,road,1,1,1\ncriminal,wall,0,0,0\n",
            ),
        )
        .unwrap();
        let w = grid.lines().next().unwrap().len();
        let h = grid.lines().count();
        let text = format!(
            "name = \"f\"\ncell_size = 2.0\ngrid = \"\"\"\n{grid}\n\"\"\"\n[[areas]]\nname = \"a\"\nx0 = 0\ny0 = 0\nx1 = {}\ny1 = {}\nentry = [{}, {}]\n\
             [[sois]]\nname = \"s\"\nx = {}\ny = {}\n[[police_spawns]]\nx = {}\ny = {}\n[[criminal_spawns]]\nx = {}\ny = {}\n[depot]\nx = {}\ny = {}\n",
            w - 1, h - 1, entry.0, entry.1, depot.0, depot.1, depot.0, depot.1, depot.0, depot.1, depot.0, depot.1
        );
        let map = Map::parse(Path::new("f.toml"), &text, &db).unwrap();
        (db, map)
    }

    #[test]
    fn straight_steps_split_cost_between_cells() {
        // `.=.`: depot (0,0) to (2,0): two 2 m steps, each half in open (1 m/s) and half
        // on road (2 m/s): 1/1 + 1/2 = 1.5 s per step, 3 s in all. The uav: 4 m / 4 m/s = 1 s.
        let (db, map) = fixture(".=.", (0, 0), (2, 0));
        let t = TravelTable::new(&map, &db).unwrap();
        assert_eq!(t.time(0, db.robot_by_name("ugv").unwrap()), 3.0);
        assert_eq!(t.time(0, db.robot_by_name("uav").unwrap()), 1.0);
    }

    #[test]
    fn diagonals_cost_root_two_and_walls_force_detours() {
        // `.#` / `..`: (0,0) to (1,1). The ugv goes diagonally: √2·2 m at 1 m/s = 2√2 s
        // (the model has no corner-cutting rule). Entry on the wall is invalid, so the
        // detour case uses `.#.` / `...`: (0,0) to (2,0) for the ugv = two diagonals
        // = 4√2 s; the uav flies over: 4 m / 4 m/s = 1 s.
        let (db, map) = fixture(".#\n..", (0, 0), (1, 1));
        let t = TravelTable::new(&map, &db).unwrap();
        let ugv = db.robot_by_name("ugv").unwrap();
        assert!((t.time(0, ugv) - 2.0 * 2f64.sqrt()).abs() < 1e-12);
        let (db, map) = fixture(".#.\n...", (0, 0), (2, 0));
        let t = TravelTable::new(&map, &db).unwrap();
        assert!((t.time(0, ugv) - 4.0 * 2f64.sqrt()).abs() < 1e-12);
        assert_eq!(t.time(0, db.robot_by_name("uav").unwrap()), 1.0);
    }

    #[test]
    fn the_memory_estimate_counts_every_search_running_at_once() {
        let (_, map) = fixture(".=.\n...", (0, 0), (2, 0));
        let per_cell = TerrainGraph::bytes_per_cell() + crate::db::SEARCH_BYTES_PER_CELL;
        assert_eq!(TravelTable::memory(&map, 1).total(), 6 * per_cell);
        assert_eq!(TravelTable::memory(&map, 3).total(), 18 * per_cell);
    }

    #[test]
    fn unreachable_is_infinite() {
        // A wall column cuts the grid: the ugv cannot reach the far side.
        let (db, map) = fixture(".#.\n.#.", (0, 0), (2, 1));
        let t = TravelTable::new(&map, &db).unwrap();
        assert_eq!(t.time(0, db.robot_by_name("ugv").unwrap()), f64::INFINITY);
        assert!(t.time(0, db.robot_by_name("uav").unwrap()).is_finite());
    }
}

//! Maps made by code: the eight orientations of a map (rotations and mirror images) and
//! seeded random layouts of the database's terrains with spawns and sites placed on
//! ground the criminal can cross. A generalist trained on them cannot learn a map's
//! layout by heart (docs/generalist.md); every map made here is written as the TOML a
//! user would write and read back through [`Map::parse`], so it is checked like a file.

#![forbid(unsafe_code)]

use std::collections::VecDeque;
use std::fmt::Write as _;
use std::path::Path;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::{Cell, Database, Map, RobotKind};
use crate::error::{Error, Result};

/// A map as glyphs and points, before it is parsed.
#[derive(Debug, Clone, PartialEq)]
pub struct Sketch {
    /// Map name.
    pub name: String,
    /// Side of a cell in metres.
    pub cell_size_m: f64,
    /// Rows of glyphs, top row first (y is the row, x the column).
    pub rows: Vec<Vec<char>>,
    /// Sites of interest: name and cell.
    pub sois: Vec<(String, [u32; 2])>,
    /// Police spawn cells.
    pub police: Vec<[u32; 2]>,
    /// Criminal spawn cells.
    pub criminal: Vec<[u32; 2]>,
    /// The one task area's entry cell (the area is the whole map).
    pub entry: [u32; 2],
}

impl Sketch {
    /// `map`'s glyphs and points (its first area's entry; areas other than a whole-map
    /// one are not kept).
    pub fn of_map(map: &Map, db: &Database) -> Self {
        let rows = (0..map.height)
            .map(|y| {
                (0..map.width)
                    .map(|x| db.terrains()[map.terrain(Cell { x, y }).index()].glyph)
                    .collect()
            })
            .collect();
        let xy = |c: &Cell| [c.x, c.y];
        let entry = map.areas.first().map_or([0, 0], |a| xy(&a.entry));
        Self {
            name: map.name.clone(),
            cell_size_m: map.cell_size_m,
            rows,
            sois: map
                .sois
                .iter()
                .map(|s| (s.name.clone(), xy(&s.cell)))
                .collect(),
            police: map.police_spawns.iter().map(xy).collect(),
            criminal: map.criminal_spawns.iter().map(xy).collect(),
            entry,
        }
    }

    fn width(&self) -> u32 {
        self.rows.first().map_or(0, Vec::len) as u32
    }

    fn height(&self) -> u32 {
        self.rows.len() as u32
    }

    /// The sketch in orientation `k` (0..8, taken mod 8): bit 0 mirrors left-right,
    /// bit 1 top-bottom, bit 2 swaps the axes (transposes) after the mirrors; 0 is
    /// the sketch itself. Named `name`.
    pub fn oriented(&self, k: u8, name: &str) -> Self {
        let (w, h) = (self.width(), self.height());
        let at = |[x, y]: [u32; 2]| -> [u32; 2] {
            let x = if k & 1 == 1 { w - 1 - x } else { x };
            let y = if k & 2 == 2 { h - 1 - y } else { y };
            if k & 4 == 4 {
                [y, x]
            } else {
                [x, y]
            }
        };
        let (nw, nh) = if k & 4 == 4 { (h, w) } else { (w, h) };
        let mut rows = vec![vec![' '; nw as usize]; nh as usize];
        for (y, row) in self.rows.iter().enumerate() {
            for (x, g) in row.iter().enumerate() {
                let [nx, ny] = at([x as u32, y as u32]);
                rows[ny as usize][nx as usize] = *g;
            }
        }
        Self {
            name: name.to_string(),
            cell_size_m: self.cell_size_m,
            rows,
            sois: self.sois.iter().map(|(n, c)| (n.clone(), at(*c))).collect(),
            police: self.police.iter().map(|c| at(*c)).collect(),
            criminal: self.criminal.iter().map(|c| at(*c)).collect(),
            entry: at(self.entry),
        }
    }

    /// The sketch as a map file's text.
    pub fn to_toml(&self) -> String {
        let mut s = format!(
            "# Made by mixrl::db::procgen.\nname = \"{}\"\ncell_size = {:?}\ngrid = \"\"\"\n",
            self.name, self.cell_size_m
        );
        for row in &self.rows {
            s.extend(row.iter());
            s.push('\n');
        }
        let [ex, ey] = self.entry;
        let _ = write!(
            s,
            "\"\"\"\n\n[[areas]]\nname = \"{}\"\nx0 = 0\ny0 = 0\nx1 = {}\ny1 = {}\nentry = [{ex}, {ey}]\n",
            self.name,
            self.width() - 1,
            self.height() - 1
        );
        for (n, [x, y]) in &self.sois {
            let _ = write!(s, "\n[[sois]]\nname = \"{n}\"\nx = {x}\ny = {y}\n");
        }
        for (table, cells) in [
            ("police_spawns", &self.police),
            ("criminal_spawns", &self.criminal),
        ] {
            for [x, y] in cells {
                let _ = write!(s, "\n[[{table}]]\nx = {x}\ny = {y}\n");
            }
        }
        s
    }

    /// The sketch parsed as a map of `db` (checked like a file, named by its name).
    pub fn to_map(&self, db: &Database) -> Result<Map> {
        let label = format!("<generated map {}>", self.name);
        Ok(Map::parse(Path::new(&label), &self.to_toml(), db)?)
    }
}

/// Side of a generated map, in cells (the bundled maps' 50: 100 m at 2 m a cell).
pub const GENERATED_SIDE: u32 = 50;

/// A seeded random map of `db`'s terrains, `GENERATED_SIDE` cells a side, 2 m cells:
/// the first terrain as ground, then 6 to 14 rectangles, discs and (of terrains solid for
/// nobody) bands of the others;
/// two police spawns by an edge, two criminal spawns at least 0.6 of the side away, two
/// sites at least 0.3 of the side from the criminal, every one on ground a ground robot
/// crosses and connected to the others over such ground. The same seed gives the same
/// map.
pub fn generated_map(db: &Database, seed: u64, name: &str) -> Result<Map> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    for _ in 0..200 {
        if let Some(sketch) = try_sketch(db, &mut rng, name) {
            return sketch.to_map(db);
        }
    }
    Err(Error::request(format!(
        "no connected layout found for generated map '{name}' (seed {seed}) in 200 draws"
    )))
}

/// One draw of a layout and its points, `None` when they do not fit.
fn try_sketch(db: &Database, rng: &mut ChaCha8Rng, name: &str) -> Option<Sketch> {
    let n = GENERATED_SIDE as usize;
    let glyphs: Vec<char> = db.terrains().iter().map(|t| t.glyph).collect();
    let mut rows = vec![vec![glyphs[0]; n]; n];
    if glyphs.len() > 1 {
        for _ in 0..rng.random_range(6..=14) {
            let t = rng.random_range(1..glyphs.len());
            let solid = db.terrains()[t].solid_for != super::Solid::None;
            draw_shape(&mut rows, rng, glyphs[t], solid);
        }
    }
    let free: Vec<Vec<bool>> = rows
        .iter()
        .map(|r| {
            r.iter()
                .map(|g| {
                    db.terrain_by_glyph(*g)
                        .is_some_and(|t| !db.terrains()[t.index()].solid_for.blocks(RobotKind::Ugv))
                })
                .collect()
        })
        .collect();
    let open = free.iter().flatten().filter(|f| **f).count();
    if (open as f64) < 0.55 * (n * n) as f64 {
        return None;
    }
    let points = place_points(&free, rng)?;
    Some(Sketch {
        name: name.to_string(),
        cell_size_m: 2.0,
        rows,
        sois: vec![("site_a".into(), points[4]), ("site_b".into(), points[5])],
        police: vec![points[0], points[1]],
        criminal: vec![points[2], points[3]],
        entry: points[4],
    })
}

/// A rectangle, a disc or (not for a `solid` terrain, which would wall the map off) a
/// full-length band of glyph `g`.
fn draw_shape(rows: &mut [Vec<char>], rng: &mut ChaCha8Rng, g: char, solid: bool) {
    let n = rows.len() as i64;
    let (cx, cy) = (rng.random_range(0..n), rng.random_range(0..n));
    let kind = rng.random_range(0..if solid { 2 } else { 3 });
    let (w, h) = (rng.random_range(3..=14i64), rng.random_range(3..=14i64));
    let r = rng.random_range(2..=7i64);
    let width = rng.random_range(2..=5i64);
    let horizontal = rng.random_bool(0.5);
    for y in 0..n {
        for x in 0..n {
            let inside = match kind {
                0 => (x - cx).abs() * 2 <= w && (y - cy).abs() * 2 <= h,
                1 => (x - cx).pow(2) + (y - cy).pow(2) <= r * r,
                _ if horizontal => (y - cy).abs() * 2 < width,
                _ => (x - cx).abs() * 2 < width,
            };
            if inside {
                rows[y as usize][x as usize] = g;
            }
        }
    }
}

/// Police spawn pair, criminal spawn pair and two sites on free cells, all connected.
fn place_points(free: &[Vec<bool>], rng: &mut ChaCha8Rng) -> Option<Vec<[u32; 2]>> {
    let n = free.len() as u32;
    let ok = |[x, y]: [u32; 2]| x < n && y < n && free[y as usize][x as usize];
    let dist = |a: [u32; 2], b: [u32; 2]| {
        (f64::from(a[0]) - f64::from(b[0])).hypot(f64::from(a[1]) - f64::from(b[1]))
    };
    let along = rng.random_range(2..n - 3);
    let off = rng.random_range(1..=2);
    let (p0, p1) = match rng.random_range(0..4) {
        0 => ([along, off], [along + 1, off]),
        1 => ([along, n - 1 - off], [along + 1, n - 1 - off]),
        2 => ([off, along], [off, along + 1]),
        _ => ([n - 1 - off, along], [n - 1 - off, along + 1]),
    };
    let mut pick = |far_from: &[[u32; 2]], min: f64| -> Option<[u32; 2]> {
        (0..400)
            .map(|_| [rng.random_range(1..n - 1), rng.random_range(1..n - 1)])
            .find(|&c| ok(c) && far_from.iter().all(|&f| dist(c, f) >= min))
    };
    let c0 = pick(&[p0], 0.6 * f64::from(n))?;
    let c1 = [c0[0] - 1, c0[1] + 1];
    let s0 = pick(&[c0, p0], 0.3 * f64::from(n))?;
    let s1 = pick(&[c0, p0, s0], 0.3 * f64::from(n))?;
    let all = [p0, p1, c0, c1, s0, s1];
    let reach = reachable(free, c0);
    all.iter()
        .all(|&c| ok(c) && reach[c[1] as usize][c[0] as usize])
        .then(|| all.to_vec())
}

/// Cells reachable from `from` over free cells (4-neighbours).
fn reachable(free: &[Vec<bool>], from: [u32; 2]) -> Vec<Vec<bool>> {
    let n = free.len();
    let mut seen = vec![vec![false; n]; n];
    let mut queue = VecDeque::from([(from[0] as usize, from[1] as usize)]);
    seen[from[1] as usize][from[0] as usize] = true;
    while let Some((x, y)) = queue.pop_front() {
        let next = [
            (x.wrapping_sub(1), y),
            (x + 1, y),
            (x, y.wrapping_sub(1)),
            (x, y + 1),
        ];
        for (nx, ny) in next {
            if nx < n && ny < n && free[ny][nx] && !seen[ny][nx] {
                seen[ny][nx] = true;
                queue.push_back((nx, ny));
            }
        }
    }
    seen
}

#[cfg(test)]
mod tests {
    use super::*;

    fn db() -> Database {
        crate::db::DataDir::resolve(None)
            .unwrap()
            .database()
            .unwrap()
    }

    #[test]
    fn orientations_move_every_cell_and_point_and_compose_back() {
        let db = db();
        let data = crate::db::DataDir::resolve(None).unwrap();
        let map = data.map("library", &db).unwrap();
        let s = Sketch::of_map(&map, &db);
        assert_eq!(s.to_map(&db).unwrap().police_spawns, map.police_spawns);
        // Mirrored left-right: the spawn at x = 1 is at x = 48, its terrain kept.
        let m = s.oriented(1, "m");
        assert_eq!(m.police[0], [48, s.police[0][1]]);
        let parsed = m.to_map(&db).unwrap();
        let c = map.police_spawns[0];
        assert_eq!(
            parsed.terrain(Cell {
                x: 49 - c.x,
                y: c.y
            }),
            map.terrain(c)
        );
        // Transposed: (x, y) -> (y, x); twice is the identity; all eight differ.
        let t = s.oriented(4, "t");
        assert_eq!(t.sois[0].1, [s.sois[0].1[1], s.sois[0].1[0]]);
        assert_eq!(t.oriented(4, &s.name), s);
        let all: Vec<_> = (0..8).map(|k| s.oriented(k, "x").rows).collect();
        for i in 0..8 {
            for j in 0..i {
                assert_ne!(all[i], all[j], "orientations {i} and {j}");
            }
        }
    }

    #[test]
    fn generated_maps_are_seeded_connected_and_varied() {
        let db = db();
        let a = generated_map(&db, 3, "g").unwrap();
        assert_eq!(a, generated_map(&db, 3, "g").unwrap());
        let b = generated_map(&db, 4, "g").unwrap();
        assert_ne!(a.police_spawns, b.police_spawns);
        let ugv_free = |m: &Map, c: Cell| {
            !db.terrains()[m.terrain(c).index()]
                .solid_for
                .blocks(RobotKind::Ugv)
        };
        for seed in 0..20 {
            let m = generated_map(&db, seed, "g").unwrap();
            assert_eq!((m.width, m.height), (GENERATED_SIDE, GENERATED_SIDE));
            let points: Vec<Cell> = m
                .police_spawns
                .iter()
                .chain(&m.criminal_spawns)
                .chain(m.sois.iter().map(|s| &s.cell))
                .copied()
                .collect();
            assert_eq!(points.len(), 6);
            assert!(points.iter().all(|&c| ugv_free(&m, c)), "seed {seed}");
            let free: Vec<Vec<bool>> = (0..m.height)
                .map(|y| (0..m.width).map(|x| ugv_free(&m, Cell { x, y })).collect())
                .collect();
            let c = m.criminal_spawns[0];
            let reach = reachable(&free, [c.x, c.y]);
            assert!(points.iter().all(|p| reach[p.y as usize][p.x as usize]));
            let d = f64::from(c.x.abs_diff(m.police_spawns[0].x))
                .hypot(f64::from(c.y.abs_diff(m.police_spawns[0].y)));
            assert!(d >= 30.0, "seed {seed}: criminal {d} cells from the police");
        }
    }
}

//! Maps: a terrain grid, task areas, sites of interest, spawns and an optional depot.

#![forbid(unsafe_code)]

use std::ops::Range;
use std::path::{Path, PathBuf};

use serde::Deserialize;
use toml::Spanned;

use super::capabilities::{Database, RobotKind, TerrainId};
use crate::error::{line_col, read_to_string, DataError, Result};

/// A grid cell: `x` is the column from the left, `y` the row from the top (0-based).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Cell {
    /// Column from the left.
    pub x: u32,
    /// Row from the top.
    pub y: u32,
}

/// A task area: an inclusive rectangle of cells with an entry cell.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Area {
    /// Name, unique within the map.
    pub name: String,
    /// Left column (inclusive).
    pub x0: u32,
    /// Top row (inclusive).
    pub y0: u32,
    /// Right column (inclusive).
    pub x1: u32,
    /// Bottom row (inclusive).
    pub y1: u32,
    /// Where a team arrives; default the centre cell `((x0+x1)/2, (y0+y1)/2)`.
    pub entry: Cell,
}

impl Area {
    /// Number of cells in the rectangle.
    pub fn n_cells(&self) -> u64 {
        u64::from(self.x1 - self.x0 + 1) * u64::from(self.y1 - self.y0 + 1)
    }

    /// Whether `c` lies in the rectangle.
    pub fn contains(&self, c: Cell) -> bool {
        (self.x0..=self.x1).contains(&c.x) && (self.y0..=self.y1).contains(&c.y)
    }
}

/// A named site of interest (a goal of the target).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Site {
    /// Name.
    pub name: String,
    /// Its cell.
    pub cell: Cell,
}

/// A grid of `width` × `height` cells stored row-major: the one place a cell's index
/// in a per-cell vector is computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Grid {
    /// Columns.
    pub width: u32,
    /// Rows.
    pub height: u32,
}

impl Grid {
    /// Cells in the grid.
    pub fn len(self) -> usize {
        self.width as usize * self.height as usize
    }

    /// Whether the grid has no cell.
    pub fn is_empty(self) -> bool {
        self.len() == 0
    }

    /// The index of cell `c` (inside the grid) in a row-major per-cell vector.
    pub fn index(self, c: Cell) -> usize {
        c.y as usize * self.width as usize + c.x as usize
    }

    /// The cell at index `i` (below [`Grid::len`]).
    pub fn cell(self, i: usize) -> Cell {
        let w = self.width as usize;
        Cell {
            x: (i % w) as u32,
            y: (i / w) as u32,
        }
    }

    /// The cell at signed coordinates (`x`, `y`), `None` outside the grid.
    pub fn at(self, x: i64, y: i64) -> Option<Cell> {
        let inside = x >= 0 && y >= 0 && x < i64::from(self.width) && y < i64::from(self.height);
        inside.then_some(Cell {
            x: x as u32,
            y: y as u32,
        })
    }
}

/// A validated map.
#[derive(Debug, Clone, PartialEq)]
pub struct Map {
    /// Name from the file.
    pub name: String,
    /// The file it was read from (or a label).
    pub path: PathBuf,
    /// Side of a cell in metres.
    pub cell_size_m: f64,
    /// Columns.
    pub width: u32,
    /// Rows.
    pub height: u32,
    cells: Vec<TerrainId>,
    /// Task areas, in file order.
    pub areas: Vec<Area>,
    /// Sites of interest.
    pub sois: Vec<Site>,
    /// Police spawn cells.
    pub police_spawns: Vec<Cell>,
    /// Target spawn cells.
    pub criminal_spawns: Vec<Cell>,
    /// Police depot, required by multi-area planning.
    pub depot: Option<Cell>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawMap {
    name: Spanned<String>,
    cell_size: Spanned<f64>,
    grid: Spanned<String>,
    areas: Spanned<Vec<Spanned<RawArea>>>,
    sois: Spanned<Vec<Spanned<RawSite>>>,
    police_spawns: Spanned<Vec<Spanned<RawPoint>>>,
    criminal_spawns: Spanned<Vec<Spanned<RawPoint>>>,
    depot: Option<Spanned<RawPoint>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawArea {
    name: String,
    x0: i64,
    y0: i64,
    x1: i64,
    y1: i64,
    entry: Option<Vec<i64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSite {
    name: String,
    x: i64,
    y: i64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawPoint {
    x: i64,
    y: i64,
}

/// Largest grid side accepted, in cells.
pub const MAX_SIDE: u32 = 4096;

/// Range of `cell_size` accepted, in metres (a centimetre to ten kilometres): the
/// physics works in f32 metres and needs a world wider than a millimetre.
pub const CELL_SIZE_M: (f64, f64) = (0.01, 10_000.0);

struct Ctx<'a> {
    path: &'a Path,
    text: &'a str,
}

impl Ctx<'_> {
    fn err(&self, span: Range<usize>, field: &str, msg: impl Into<String>) -> DataError {
        let (line, _) = line_col(self.text, span.start);
        DataError::new(self.path, Some(line), field, msg)
    }
}

impl Map {
    /// Load and validate a map file against the database's terrains.
    pub fn load(path: &Path, db: &Database) -> Result<Self> {
        let text = read_to_string(path)?;
        Ok(Self::parse(path, &text, db)?)
    }

    /// Parse and validate map text; `path` is used in messages.
    pub fn parse(path: &Path, text: &str, db: &Database) -> Result<Self, DataError> {
        let ctx = Ctx { path, text };
        let raw = deserialize(path, text)?;
        let (name, cell_size_m) = check_header(&ctx, &raw)?;
        let (width, height, cells) = parse_grid(&ctx, &raw.grid, db)?;
        let mut map = Map {
            name,
            path: path.to_path_buf(),
            cell_size_m,
            width,
            height,
            cells,
            areas: Vec::new(),
            sois: Vec::new(),
            police_spawns: Vec::new(),
            criminal_spawns: Vec::new(),
            depot: None,
        };
        map.areas = map.parse_areas(&ctx, &raw.areas, db)?;
        map.sois = map.parse_sois(&ctx, &raw.sois, db)?;
        map.police_spawns = map.spawns(&ctx, "police_spawns", &raw.police_spawns, db)?;
        map.criminal_spawns = map.spawns(&ctx, "criminal_spawns", &raw.criminal_spawns, db)?;
        map.depot = map.parse_depot(&ctx, &raw.depot, db)?;
        Ok(map)
    }

    /// Terrain of cell `c` (which must be inside the grid).
    pub fn terrain(&self, c: Cell) -> TerrainId {
        self.cells[self.grid().index(c)]
    }

    /// Its cell grid.
    pub fn grid(&self) -> Grid {
        Grid {
            width: self.width,
            height: self.height,
        }
    }

    /// Whether `c` is inside the grid.
    pub fn in_bounds(&self, c: Cell) -> bool {
        c.x < self.width && c.y < self.height
    }

    /// The area called `name`.
    pub fn area(&self, name: &str) -> Option<&Area> {
        self.areas.iter().find(|a| a.name == name)
    }

    /// Index of the area called `name`, or a request error for option `opt` listing the
    /// map's areas.
    pub fn area_index(&self, name: &str, opt: &str) -> crate::error::Result<usize> {
        self.areas
            .iter()
            .position(|a| a.name == name)
            .ok_or_else(|| {
                crate::error::Error::request(format!(
                    "{opt}: map '{}' has no area '{name}' (areas: {})",
                    self.name,
                    self.areas
                        .iter()
                        .map(|a| a.name.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                ))
            })
    }

    /// Number of cells of each terrain (indexed by [`TerrainId::index`]) in `area`.
    pub fn terrain_counts(&self, area: &Area, n_terrains: usize) -> Vec<u64> {
        let mut counts = vec![0u64; n_terrains];
        for y in area.y0..=area.y1 {
            for x in area.x0..=area.x1 {
                counts[self.terrain(Cell { x, y }).index()] += 1;
            }
        }
        counts
    }

    fn coord(
        &self,
        ctx: &Ctx,
        span: Range<usize>,
        field: &str,
        v: i64,
        is_x: bool,
    ) -> Result<u32, DataError> {
        let (lim, axis) = if is_x {
            (self.width, "width")
        } else {
            (self.height, "height")
        };
        if v < 0 || v >= i64::from(lim) {
            return Err(ctx.err(
                span,
                field,
                format!("{v} is outside the grid (0..{lim}, grid {axis} {lim})"),
            ));
        }
        Ok(v as u32)
    }

    fn point(
        &self,
        ctx: &Ctx,
        span: Range<usize>,
        field: &str,
        x: i64,
        y: i64,
    ) -> Result<Cell, DataError> {
        Ok(Cell {
            x: self.coord(ctx, span.clone(), &format!("{field}.x"), x, true)?,
            y: self.coord(ctx, span, &format!("{field}.y"), y, false)?,
        })
    }

    fn check_ground(
        &self,
        ctx: &Ctx,
        span: Range<usize>,
        field: &str,
        c: Cell,
        db: &Database,
        defaulted: bool,
    ) -> Result<(), DataError> {
        let t = db.terrain(self.terrain(c));
        if t.solid_for.blocks(RobotKind::Ugv) {
            let hint = if defaulted {
                " (the default entry is the centre cell; set `entry = [x, y]`)"
            } else {
                ""
            };
            return Err(ctx.err(
                span,
                field,
                format!(
                    "cell [{}, {}] is on solid terrain '{}'{hint}",
                    c.x, c.y, t.name
                ),
            ));
        }
        Ok(())
    }

    fn spawns(
        &self,
        ctx: &Ctx,
        key: &str,
        raw: &Spanned<Vec<Spanned<RawPoint>>>,
        db: &Database,
    ) -> Result<Vec<Cell>, DataError> {
        if raw.get_ref().is_empty() {
            return Err(ctx.err(
                raw.span(),
                key,
                "a map needs at least one spawn of each side",
            ));
        }
        let mut out = Vec::new();
        for (i, p) in raw.get_ref().iter().enumerate() {
            let field = format!("{key}[{i}]");
            let c = self.point(ctx, p.span(), &field, p.get_ref().x, p.get_ref().y)?;
            self.check_ground(ctx, p.span(), &field, c, db, false)?;
            out.push(c);
        }
        Ok(out)
    }

    /// The task areas: at least one, names unique and non-empty, each rectangle inside the
    /// grid and non-empty, its entry inside it and on ground a UGV can stand on.
    fn parse_areas(
        &self,
        ctx: &Ctx,
        raw: &Spanned<Vec<Spanned<RawArea>>>,
        db: &Database,
    ) -> Result<Vec<Area>, DataError> {
        if raw.get_ref().is_empty() {
            return Err(ctx.err(raw.span(), "areas", "a map needs at least one task area"));
        }
        let mut names = std::collections::HashSet::new();
        let mut out = Vec::new();
        for (i, a) in raw.get_ref().iter().enumerate() {
            let span = a.span();
            let a = a.get_ref();
            let f = |k: &str| format!("areas[{i}].{k}");
            if a.name.is_empty() {
                return Err(ctx.err(span, &f("name"), "empty"));
            }
            if !names.insert(a.name.as_str()) {
                return Err(ctx.err(span, &f("name"), format!("duplicate area '{}'", a.name)));
            }
            out.push(self.parse_area(ctx, span, i, a, db)?);
        }
        Ok(out)
    }

    /// Task area `i`'s rectangle and entry.
    fn parse_area(
        &self,
        ctx: &Ctx,
        span: Range<usize>,
        i: usize,
        a: &RawArea,
        db: &Database,
    ) -> Result<Area, DataError> {
        let f = |k: &str| format!("areas[{i}].{k}");
        let x0 = self.coord(ctx, span.clone(), &f("x0"), a.x0, true)?;
        let y0 = self.coord(ctx, span.clone(), &f("y0"), a.y0, false)?;
        let x1 = self.coord(ctx, span.clone(), &f("x1"), a.x1, true)?;
        let y1 = self.coord(ctx, span.clone(), &f("y1"), a.y1, false)?;
        if x1 < x0 || y1 < y0 {
            return Err(ctx.err(
                span,
                &f(if x1 < x0 { "x1" } else { "y1" }),
                format!("area '{}' is empty: x {x0}..={x1}, y {y0}..={y1}", a.name),
            ));
        }
        let entry = match a.entry.as_deref() {
            Some(&[x, y]) => Cell {
                x: self.coord(ctx, span.clone(), &f("entry"), x, true)?,
                y: self.coord(ctx, span.clone(), &f("entry"), y, false)?,
            },
            Some(other) => {
                return Err(ctx.err(
                    span,
                    &f("entry"),
                    format!("entry has {} numbers; it is [x, y]", other.len()),
                ))
            }
            None => Cell {
                x: (x0 + x1) / 2,
                y: (y0 + y1) / 2,
            },
        };
        let area = Area {
            name: a.name.clone(),
            x0,
            y0,
            x1,
            y1,
            entry,
        };
        if !area.contains(entry) {
            return Err(ctx.err(
                span,
                &f("entry"),
                format!("entry [{}, {}] is outside the area", entry.x, entry.y),
            ));
        }
        self.check_ground(ctx, span, &f("entry"), entry, db, a.entry.is_none())?;
        Ok(area)
    }

    /// The sites of interest: at least one, names unique and non-empty, each on ground
    /// inside the grid.
    fn parse_sois(
        &self,
        ctx: &Ctx,
        raw: &Spanned<Vec<Spanned<RawSite>>>,
        db: &Database,
    ) -> Result<Vec<Site>, DataError> {
        if raw.get_ref().is_empty() {
            return Err(ctx.err(
                raw.span(),
                "sois",
                "a map needs at least one site of interest",
            ));
        }
        let mut names = std::collections::HashSet::new();
        let mut out = Vec::new();
        for (i, s) in raw.get_ref().iter().enumerate() {
            let span = s.span();
            let s = s.get_ref();
            let field = format!("sois[{i}]");
            if s.name.is_empty() {
                return Err(ctx.err(span, &format!("{field}.name"), "empty"));
            }
            if !names.insert(s.name.as_str()) {
                return Err(ctx.err(
                    span,
                    &format!("{field}.name"),
                    format!("duplicate site '{}'", s.name),
                ));
            }
            let cell = self.point(ctx, span.clone(), &field, s.x, s.y)?;
            self.check_ground(ctx, span, &field, cell, db, false)?;
            out.push(Site {
                name: s.name.clone(),
                cell,
            });
        }
        Ok(out)
    }

    /// The optional depot, on ground inside the grid.
    fn parse_depot(
        &self,
        ctx: &Ctx,
        raw: &Option<Spanned<RawPoint>>,
        db: &Database,
    ) -> Result<Option<Cell>, DataError> {
        let Some(d) = raw else { return Ok(None) };
        let cell = self.point(ctx, d.span(), "depot", d.get_ref().x, d.get_ref().y)?;
        self.check_ground(ctx, d.span(), "depot", cell, db, false)?;
        Ok(Some(cell))
    }
}

/// The file as TOML, a syntax or schema error naming its line and column.
fn deserialize(path: &Path, text: &str) -> Result<RawMap, DataError> {
    toml::from_str(text).map_err(|e| {
        let (line, col) = e.span().map_or((1, 1), |s| line_col(text, s.start));
        let msg = e.message().replace('\n', " ");
        DataError::new(path, Some(line), "", msg.trim().to_string()).at_col(col)
    })
}

/// The map's name (non-empty) and cell size (within [`CELL_SIZE_M`]).
fn check_header(ctx: &Ctx, raw: &RawMap) -> Result<(String, f64), DataError> {
    let name = raw.name.get_ref().clone();
    if name.is_empty() {
        return Err(ctx.err(raw.name.span(), "name", "empty"));
    }
    let cell_size_m = *raw.cell_size.get_ref();
    if !(CELL_SIZE_M.0..=CELL_SIZE_M.1).contains(&cell_size_m) {
        return Err(ctx.err(
            raw.cell_size.span(),
            "cell_size",
            format!(
                "{cell_size_m} must be a number of metres in {}..={}",
                CELL_SIZE_M.0, CELL_SIZE_M.1
            ),
        ));
    }
    Ok((name, cell_size_m))
}

fn parse_grid(
    ctx: &Ctx,
    grid: &Spanned<String>,
    db: &Database,
) -> Result<(u32, u32, Vec<TerrainId>), DataError> {
    let span = grid.span();
    let (open_line, _) = line_col(ctx.text, span.start);
    let raw_after = &ctx.text[span.start.min(ctx.text.len())..];
    // A multi-line string's first newline is trimmed by TOML: the first row is on the next line.
    let first_line = if raw_after.starts_with("\"\"\"\n")
        || raw_after.starts_with("\"\"\"\r\n")
        || raw_after.starts_with("'''\n")
        || raw_after.starts_with("'''\r\n")
    {
        open_line + 1
    } else {
        open_line
    };
    let mut s = grid.get_ref().as_str();
    s = s.strip_prefix('\n').unwrap_or(s);
    s = s
        .strip_suffix("\r\n")
        .or_else(|| s.strip_suffix('\n'))
        .unwrap_or(s);
    if s.is_empty() {
        return Err(ctx.err(span, "grid", "empty grid"));
    }
    let rows: Vec<&str> = s
        .split('\n')
        .map(|r| r.strip_suffix('\r').unwrap_or(r))
        .collect();
    let width = rows[0].chars().count();
    let height = rows.len();
    if width as u64 > u64::from(MAX_SIDE) || height as u64 > u64::from(MAX_SIDE) {
        return Err(ctx.err(
            span,
            "grid",
            format!("grid is {width}x{height} cells; at most {MAX_SIDE} per side"),
        ));
    }
    let mut cells = Vec::with_capacity(width * height);
    for (y, row) in rows.iter().enumerate() {
        let line = first_line + y;
        let n = row.chars().count();
        if n != width {
            return Err(DataError::new(
                ctx.path,
                Some(line),
                "grid",
                format!("ragged grid: row {y} has {n} cells, row 0 has {width}"),
            )
            .at_col(n.min(width) + 1));
        }
        for (x, g) in row.chars().enumerate() {
            let t = db.terrain_by_glyph(g).ok_or_else(|| {
                DataError::new(
                    ctx.path,
                    Some(line),
                    "grid",
                    format!("unknown glyph '{g}' at cell x={x}, y={y} (not in terrains.csv)"),
                )
                .at_col(x + 1)
            })?;
            cells.push(t);
        }
    }
    Ok((width as u32, height as u32, cells))
}

#[cfg(test)]
mod tests {
    use super::{Cell, Grid};

    #[test]
    fn a_grid_indexes_row_major_and_knows_its_edges() {
        let g = Grid {
            width: 5,
            height: 3,
        };
        assert_eq!(g.len(), 15);
        assert_eq!(g.index(Cell { x: 4, y: 0 }), 4);
        assert_eq!(g.index(Cell { x: 0, y: 1 }), 5);
        assert_eq!(g.index(Cell { x: 2, y: 2 }), 12);
        for i in 0..g.len() {
            assert_eq!(g.index(g.cell(i)), i);
        }
        assert_eq!(g.at(4, 2), Some(Cell { x: 4, y: 2 }));
        for (x, y) in [(-1, 0), (0, -1), (5, 0), (0, 3)] {
            assert_eq!(g.at(x, y), None, "({x}, {y})");
        }
    }
}

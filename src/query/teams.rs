//! `teams`: the fleet's subsets ranked by f_p for each task area, as typed rows.

#![forbid(unsafe_code)]

use std::path::PathBuf;

use crate::db::{Area, DataDir, Database, Fleet, Map, Scenario};
use crate::error::{Error, Result};
use crate::optimize::{rank, RankRequest, RankedTeam, Ranking};
use crate::proficiency::{check_xi, AreaProfile, ModelChoice, ModelKind, Scorer};

/// What to rank: the options of `mixrl teams`.
#[derive(Debug, Clone, PartialEq)]
pub struct TeamsRequest {
    /// Data directory (`None`: the default search).
    pub data_dir: Option<PathBuf>,
    /// Scenario config (`None`: the defaults): ξ and the quorum q.
    pub config: Option<PathBuf>,
    /// Map: a bundled name or a path.
    pub map: String,
    /// One task area (`None`: every area of the map).
    pub area: Option<String>,
    /// Fleet: a bundled name or a path.
    pub fleet: String,
    /// Subset sizes MIN..=MAX (`None`: the quorum q).
    pub size: Option<(usize, usize)>,
    /// ξ (`None`: the scenario's).
    pub xi: Option<f64>,
    /// Subsets listed per area.
    pub top: usize,
    /// The scoring model.
    pub model: ModelKind,
    /// The calibrated table or fitted parameter file (`None`: the data directory's).
    pub table: Option<PathBuf>,
}

impl TeamsRequest {
    /// `mixrl teams`' defaults on `map` with `fleet`: every area, size q, the scenario's
    /// ξ, the top 5, model v1.
    pub fn new(map: &str, fleet: &str) -> Self {
        Self {
            data_dir: None,
            config: None,
            map: map.to_string(),
            area: None,
            fleet: fleet.to_string(),
            size: None,
            xi: None,
            top: 5,
            model: ModelKind::V1,
            table: None,
        }
    }
}

/// One area's ranking with the scorer that made it.
pub struct AreaResult<'a> {
    /// The area.
    pub area: &'a Area,
    /// Its scorer (the model in use).
    pub scorer: Scorer,
    /// The ranking.
    pub ranking: Ranking,
}

/// A validated `teams` request with its map, fleet and model loaded.
pub struct TeamsJob {
    /// The map.
    pub map: Map,
    /// The fleet.
    pub fleet: Fleet,
    /// Indices of the areas to rank.
    pub areas: Vec<usize>,
    /// Sizes, ξ and how many to list.
    pub req: RankRequest,
    /// The quorum q.
    pub q: u32,
    /// The scoring model.
    pub model: ModelChoice,
}

/// "N" or "MIN..MAX".
pub fn size_label(min: usize, max: usize) -> String {
    if min == max {
        min.to_string()
    } else {
        format!("{min}..{max}")
    }
}

impl TeamsJob {
    /// Check `r` against the data (errors name the CLI's options, which are also the
    /// Python keywords).
    pub fn load(
        r: &TeamsRequest,
        data: &DataDir,
        db: &Database,
        scenario: &Scenario,
    ) -> Result<Self> {
        let map = data.map(&r.map, db)?;
        let fleet = data.fleet(&r.fleet, db)?;
        let q = scenario.model.quorum;
        let xi =
            r.xi.map_or(Ok(scenario.model.xi), |x| check_xi(x, "--xi"))?;
        let (min_size, max_size) = r.size.unwrap_or((q as usize, q as usize));
        if min_size > max_size {
            return Err(Error::request(format!(
                "--size: {min_size}..{max_size} is an empty range"
            )));
        }
        if min_size < 1 || max_size > fleet.len() {
            return Err(Error::request(format!(
                "--size: {} is outside 1..={} (fleet '{}' has {} robots)",
                size_label(min_size, max_size),
                fleet.len(),
                fleet.name,
                fleet.len()
            )));
        }
        // Each listed team holds its robot ids: a fleet of hundreds has C(n, k) subsets,
        // and an unbounded --top once asked for 2.4 GB at once.
        crate::limits::count("--top", r.top as u64, crate::limits::MAX_TOP)?;
        let areas: Vec<usize> = match &r.area {
            Some(name) => vec![map.area_index(name, "--area")?],
            None => (0..map.areas.len()).collect(),
        };
        let req = RankRequest {
            min_size,
            max_size,
            xi,
            top: r.top,
        };
        let model = ModelChoice::load(r.model, r.table.as_deref(), data, db, min_size, max_size)?;
        Ok(TeamsJob {
            map,
            fleet,
            areas,
            req,
            q,
            model,
        })
    }

    /// Rank every requested area with database `db`.
    pub fn rank_all(&self, db: &Database) -> Result<Vec<AreaResult<'_>>> {
        self.areas
            .iter()
            .map(|&ai| {
                let area = &self.map.areas[ai];
                let scorer = self.model.apply(Scorer::new(
                    db,
                    AreaProfile::new(&self.map, area, db),
                    self.q,
                ));
                let ranking = rank(&scorer, &self.fleet, &self.req)?;
                Ok(AreaResult {
                    area,
                    scorer,
                    ranking,
                })
            })
            .collect()
    }

    /// The rows of `results` (ranked with `db`), area by area, best first.
    pub fn rows(&self, db: &Database, results: &[AreaResult]) -> Vec<TeamRow> {
        results
            .iter()
            .flat_map(|r| r.ranking.teams.iter().map(move |t| self.row(db, r, t)))
            .collect()
    }

    /// One ranked team as a row.
    pub fn row(&self, db: &Database, r: &AreaResult, t: &RankedTeam) -> TeamRow {
        TeamRow {
            map: self.map.name.clone(),
            area: r.area.name.clone(),
            rank: t.rank,
            size: t.members.len(),
            robots: t.ids(&self.fleet).iter().map(|s| s.to_string()).collect(),
            types: t
                .types(&self.fleet, db)
                .iter()
                .map(|s| s.to_string())
                .collect(),
            f_p: t.f_p,
            proficient: t.proficient,
        }
    }
}

/// One ranked team: the columns of `mixrl teams --format csv`.
#[derive(Debug, Clone, PartialEq)]
pub struct TeamRow {
    /// Map name.
    pub map: String,
    /// Area name.
    pub area: String,
    /// 1-based rank within the area.
    pub rank: usize,
    /// Team size.
    pub size: usize,
    /// Robot ids, ascending.
    pub robots: Vec<String>,
    /// Their type names, in the order of `robots`.
    pub types: Vec<String>,
    /// f_p for the area.
    pub f_p: f64,
    /// f_p > ξ.
    pub proficient: bool,
}

/// One terrain's share and factors for a ranked team (`--explain`).
#[derive(Debug, Clone, PartialEq)]
pub struct TermRow {
    /// Terrain name.
    pub terrain: String,
    /// Cells of the area on it.
    pub cells: u64,
    /// Its area A_e, m².
    pub a_e_m2: f64,
    /// Its weight w_e.
    pub w_e: f64,
    /// s_e (`None` where the target cannot enter, or the model has none).
    pub s_e: Option<f64>,
    /// o_e (as `s_e`).
    pub o_e: Option<f64>,
    /// The terrain's factor f_η.
    pub f_eta: f64,
    /// The measured capture rate (calibrated model; `None` otherwise).
    pub capture_rate: Option<f64>,
    /// Whether the target can enter the terrain.
    pub target_present: bool,
}

/// Every terrain's row for team `t` of area result `r`.
pub fn term_rows(db: &Database, r: &AreaResult, t: &RankedTeam) -> Vec<TermRow> {
    r.scorer
        .explain(&t.composition)
        .iter()
        .map(|f| {
            let so = f.speed_sense();
            TermRow {
                terrain: db.terrain(f.share.terrain).name.clone(),
                cells: f.share.cells,
                a_e_m2: f.share.area_m2,
                w_e: f.share.weight,
                s_e: so.map(|x| x.0),
                o_e: so.map(|x| x.1),
                f_eta: f.f_eta,
                capture_rate: f.rate(),
                target_present: f.target_present(),
            }
        })
        .collect()
}

/// The answer of [`teams`].
#[derive(Debug, Clone, PartialEq)]
pub struct TeamsAnswer {
    /// The model that scored every row, and where its parameters came from.
    pub model: String,
    /// Every area's ranked teams, area by area, best first.
    pub rows: Vec<TeamRow>,
    /// Each row's terrain factors (`explain[k]` for `rows[k]`).
    pub explain: Vec<Vec<TermRow>>,
    /// Per area (in `rows`' order): its name and whether any subset is proficient.
    pub areas: Vec<(String, bool)>,
}

/// Rank `r.fleet`'s subsets on every requested area of `r.map`.
pub fn teams(r: &TeamsRequest) -> Result<TeamsAnswer> {
    let data = DataDir::resolve(r.data_dir.as_deref())?;
    let db = data.database()?;
    let scenario = match &r.config {
        Some(p) => Scenario::load(p)?,
        None => Scenario::default(),
    };
    let job = TeamsJob::load(r, &data, &db, &scenario)?;
    let results = job.rank_all(&db)?;
    let explain = results
        .iter()
        .flat_map(|a| {
            a.ranking
                .teams
                .iter()
                .map(|t| term_rows(&db, a, t))
                .collect::<Vec<_>>()
        })
        .collect();
    Ok(TeamsAnswer {
        model: job.model.description(),
        rows: job.rows(&db, &results),
        explain,
        areas: results
            .iter()
            .map(|a| (a.area.name.clone(), a.ranking.any_proficient()))
            .collect(),
    })
}

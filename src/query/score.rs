//! One team's proficiency per task area (`mixrl.proficiency` in Python): the f_p
//! `mixrl teams` would list for that team, from the same scorer.

#![forbid(unsafe_code)]

use std::path::PathBuf;

use crate::db::{DataDir, Scenario};
use crate::error::{Error, Result};
use crate::proficiency::{check_xi, AreaProfile, Composition, ModelChoice, ModelKind, Scorer};

/// Which team to score where.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TeamScoreRequest {
    /// Data directory (`None`: the default search).
    pub data_dir: Option<PathBuf>,
    /// Scenario config (`None`: the defaults): ξ and the quorum q.
    pub config: Option<PathBuf>,
    /// Map: a bundled name or a path.
    pub map: String,
    /// Fleet: a bundled name or a path.
    pub fleet: String,
    /// The team's robot ids from the fleet.
    pub robots: Vec<String>,
    /// One task area (`None`: every area of the map).
    pub area: Option<String>,
    /// ξ (`None`: the scenario's).
    pub xi: Option<f64>,
    /// The scoring model.
    pub model: ModelKind,
    /// The calibrated table or fitted parameter file (`None`: the data directory's).
    pub table: Option<PathBuf>,
}

/// A team's score for one area: the columns of `mixrl teams --format csv` but `rank`.
#[derive(Debug, Clone, PartialEq)]
pub struct TeamScore {
    /// Map name.
    pub map: String,
    /// Area name.
    pub area: String,
    /// Team size.
    pub size: usize,
    /// Robot ids, ascending (as `teams` lists them).
    pub robots: Vec<String>,
    /// Their type names, in the order of `robots`.
    pub types: Vec<String>,
    /// f_p for the area.
    pub f_p: f64,
    /// f_p > ξ.
    pub proficient: bool,
    /// The model that scored it, and where its parameters came from.
    pub model: String,
}

/// Score `r.robots` for every requested area.
pub fn team_proficiency(r: &TeamScoreRequest) -> Result<Vec<TeamScore>> {
    let data = DataDir::resolve(r.data_dir.as_deref())?;
    let db = data.database()?;
    let scenario = match &r.config {
        Some(p) => Scenario::load(p)?,
        None => Scenario::default(),
    };
    let xi = r.xi.map_or(Ok(scenario.model.xi), |x| check_xi(x, "xi"))?;
    let map = data.map(&r.map, &db)?;
    let fleet = data.fleet(&r.fleet, &db)?;
    if r.robots.is_empty() {
        return Err(Error::request("robots: give at least one robot id"));
    }
    let types = fleet.team_types(&r.robots)?;
    let mut members: Vec<(String, String)> = r
        .robots
        .iter()
        .zip(&types)
        .map(|(id, &t)| (id.clone(), db.robot(t).name.clone()))
        .collect();
    members.sort();
    let model = ModelChoice::load(
        r.model,
        r.table.as_deref(),
        &data,
        &db,
        types.len(),
        types.len(),
    )?;
    let areas: Vec<usize> = match &r.area {
        Some(name) => vec![map.area_index(name, "area")?],
        None => (0..map.areas.len()).collect(),
    };
    Ok(areas
        .into_iter()
        .map(|ai| {
            let area = &map.areas[ai];
            let scorer = model.apply(Scorer::new(
                &db,
                AreaProfile::new(&map, area, &db),
                scenario.model.quorum,
            ));
            let comp = Composition::from_types(scorer.n_types(), types.iter().copied());
            let f_p = scorer.f_p(&comp);
            TeamScore {
                map: map.name.clone(),
                area: area.name.clone(),
                size: members.len(),
                robots: members.iter().map(|m| m.0.clone()).collect(),
                types: members.iter().map(|m| m.1.clone()).collect(),
                f_p,
                proficient: f_p > xi,
                model: model.description(),
            }
        })
        .collect())
}

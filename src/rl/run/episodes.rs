//! `episodes.csv`: one row per training episode, written by the run as it goes and read
//! back by `report`, `reproduce`, `compare` and sweeps, through the one type
//! [`EpisodeRow`].

#![forbid(unsafe_code)]

use std::path::Path;

use crate::error::{DataError, Error, Result};
use crate::rl::EpisodeRecord;
use crate::sim::Status;

/// The file's name in a run directory.
pub(crate) const EPISODES_CSV: &str = "episodes.csv";

/// Its header: the columns of [`EpisodeRow`] in order.
pub(crate) const EPISODES_HEADER: &str =
    "episode,seed,steps,sim_steps,outcome,success,capture_time_s,police_reward,criminal_reward,engaged,phase\n";

/// One training episode as `episodes.csv` records it.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeRow {
    /// Episode index in the run.
    pub episode: u64,
    /// Its seed.
    pub seed: u64,
    /// Control steps.
    pub steps: u32,
    /// Simulator steps.
    pub sim_steps: u32,
    /// How it ended (`outcome`; the `success` column is 1 exactly for a capture).
    pub status: Status,
    /// Capture time in seconds (captures only).
    pub capture_time_s: Option<f64>,
    /// The police's summed episode reward.
    pub police_reward: f64,
    /// The criminal's episode reward.
    pub criminal_reward: f64,
    /// Fleet ids (`criminal` for the criminal) within the capture radius at the capture.
    pub engaged: Vec<String>,
    /// Curriculum phase (`main` without a curriculum, and for runs written before the
    /// column existed).
    pub phase: String,
}

impl EpisodeRow {
    /// The row of a finished episode; `name(i)` is team member i's fleet id.
    pub fn of<'a>(rec: &EpisodeRecord, name: impl Fn(usize) -> &'a str) -> Self {
        Self {
            episode: rec.index,
            seed: rec.seed,
            steps: rec.steps,
            sim_steps: rec.sim_steps,
            status: rec.status,
            capture_time_s: rec.capture_time_s,
            police_reward: rec.police_reward,
            criminal_reward: rec.criminal_reward,
            engaged: rec.engaged.iter().map(|&i| name(i).to_string()).collect(),
            phase: rec.phase.to_string(),
        }
    }

    /// Whether the police captured the criminal.
    pub fn success(&self) -> bool {
        self.status == Status::Captured
    }

    /// The row as the file holds it, newline included.
    pub fn line(&self) -> String {
        format!(
            "{},{},{},{},{},{},{},{},{},{},{}\n",
            self.episode,
            self.seed,
            self.steps,
            self.sim_steps,
            self.status.name(),
            u8::from(self.success()),
            self.capture_time_s
                .map_or(String::new(), |t| format!("{t}")),
            self.police_reward,
            self.criminal_reward,
            self.engaged.join("+"),
            self.phase,
        )
    }

    /// Every row of the `episodes.csv` at `path`; a bad field is refused with the file,
    /// line and column.
    pub fn read_all(path: &Path) -> Result<Vec<Self>> {
        let mut rdr = csv::Reader::from_reader(crate::error::open_regular(path)?);
        let headers = rdr
            .headers()
            .map_err(|e| DataError::new(path, Some(1), "", e.to_string()))?
            .clone();
        let cols = Columns::of(path, &headers)?;
        let mut rows = Vec::new();
        for (k, rec) in rdr.records().enumerate() {
            let line = k + 2;
            let rec = rec.map_err(|e| DataError::new(path, Some(line), "", e.to_string()))?;
            rows.push(cols.row(&rec, &Field { path, line }).map_err(Error::from)?);
        }
        Ok(rows)
    }
}

/// Where each column is in the file's header (`phase` may be missing: older runs).
struct Columns([usize; 10], Option<usize>);

const NAMES: [&str; 10] = [
    "episode",
    "seed",
    "steps",
    "sim_steps",
    "outcome",
    "success",
    "capture_time_s",
    "police_reward",
    "criminal_reward",
    "engaged",
];

impl Columns {
    fn of(path: &Path, headers: &csv::StringRecord) -> Result<Self> {
        let find = |name: &str| headers.iter().position(|h| h == name);
        let mut at = [0; 10];
        for (slot, name) in at.iter_mut().zip(NAMES) {
            *slot =
                find(name).ok_or_else(|| DataError::new(path, Some(1), name, "missing column"))?;
        }
        Ok(Self(at, find("phase")))
    }

    fn row(
        &self,
        rec: &csv::StringRecord,
        f: &Field<'_>,
    ) -> std::result::Result<EpisodeRow, DataError> {
        let get = |k: usize| rec.get(self.0[k]).unwrap_or("");
        let status = Status::from_name(get(4)).ok_or_else(|| f.bad("outcome", get(4)))?;
        let success = match get(5) {
            "0" => false,
            "1" => true,
            v => return Err(f.bad("success", v)),
        };
        if success != (status == Status::Captured) {
            return Err(f.error("success", format!("{} with outcome {}", get(5), get(4))));
        }
        let capture_time_s = match get(6) {
            "" => None,
            v => Some(f.finite("capture_time_s", v)?),
        };
        Ok(EpisodeRow {
            episode: get(0).parse().map_err(|_| f.bad("episode", get(0)))?,
            seed: get(1).parse().map_err(|_| f.bad("seed", get(1)))?,
            steps: get(2).parse().map_err(|_| f.bad("steps", get(2)))?,
            sim_steps: get(3).parse().map_err(|_| f.bad("sim_steps", get(3)))?,
            status,
            capture_time_s,
            police_reward: f.finite("police_reward", get(7))?,
            criminal_reward: f.finite("criminal_reward", get(8))?,
            engaged: get(9)
                .split('+')
                .filter(|s| !s.is_empty())
                .map(String::from)
                .collect(),
            phase: self
                .1
                .and_then(|i| rec.get(i))
                .unwrap_or("main")
                .to_string(),
        })
    }
}

/// A field's place, for its error.
struct Field<'a> {
    path: &'a Path,
    line: usize,
}

impl Field<'_> {
    fn error(&self, field: &str, msg: String) -> DataError {
        DataError::new(self.path, Some(self.line), field, msg)
    }

    fn bad(&self, field: &str, v: &str) -> DataError {
        self.error(field, format!("'{v}' is not valid"))
    }

    fn finite(&self, field: &str, v: &str) -> std::result::Result<f64, DataError> {
        match v.parse::<f64>() {
            Ok(x) if x.is_finite() => Ok(x),
            _ => Err(self.bad(field, v)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(status: Status, t: Option<f64>, engaged: &[&str]) -> EpisodeRow {
        EpisodeRow {
            episode: 7,
            seed: u64::MAX,
            steps: 93,
            sim_steps: 465,
            status,
            capture_time_s: t,
            police_reward: -12.375,
            criminal_reward: 0.1 + 0.2,
            engaged: engaged.iter().map(|s| s.to_string()).collect(),
            phase: "demo".into(),
        }
    }

    #[test]
    fn rows_written_are_the_rows_read() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join(EPISODES_CSV);
        let rows = [
            row(Status::Captured, Some(46.5), &["police1", "police3"]),
            row(Status::Truncated, None, &[]),
            row(Status::SiteReached, None, &[]),
        ];
        let mut text = EPISODES_HEADER.to_string();
        rows.iter().for_each(|r| text.push_str(&r.line()));
        std::fs::write(&path, &text).unwrap();
        assert_eq!(EpisodeRow::read_all(&path).unwrap(), rows);
        assert_eq!(
            rows[0].line(),
            "7,18446744073709551615,93,465,captured,1,46.5,-12.375,0.30000000000000004,police1+police3,demo\n"
        );
    }

    #[test]
    fn a_run_without_the_phase_column_reads_as_main_and_bad_fields_are_named() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join(EPISODES_CSV);
        let old = "episode,seed,steps,sim_steps,outcome,success,capture_time_s,police_reward,criminal_reward,engaged\n0,5,10,50,truncated,0,,-1,1,\n";
        std::fs::write(&path, old).unwrap();
        let rows = EpisodeRow::read_all(&path).unwrap();
        assert_eq!(
            (rows[0].phase.as_str(), rows[0].status),
            ("main", Status::Truncated)
        );
        for (line, field) in [
            ("0,5,10,50,captured,0,,-1,1,", "success"),
            ("0,5,10,50,won,0,,-1,1,", "outcome"),
            ("0,5,10,50,truncated,0,,NaN,1,", "police_reward"),
            ("x,5,10,50,truncated,0,,-1,1,", "episode"),
        ] {
            std::fs::write(
                &path,
                format!("{}{line}\n", old.lines().next().unwrap().to_owned() + "\n"),
            )
            .unwrap();
            let e = EpisodeRow::read_all(&path).unwrap_err().to_string();
            assert!(e.contains("episodes.csv:2") && e.contains(field), "{e}");
        }
    }
}

//! Helpers: run the built binary, make scratch data directories, read CSV by column name.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The repository's data directory.
pub fn data_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("data")
}

/// Run `mixrl` with `args` from the repository root.
pub fn mixrl(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_mixrl"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .env_remove("MIXRL_DATA_DIR")
        .output()
        .expect("run mixrl")
}

/// stdout as text.
pub fn stdout(o: &Output) -> String {
    String::from_utf8(o.stdout.clone()).unwrap()
}

/// stderr as text.
pub fn stderr(o: &Output) -> String {
    String::from_utf8(o.stderr.clone()).unwrap()
}

/// Assert exit 2 with exactly one stderr line containing every needle, and no panic.
pub fn assert_error(o: &Output, needles: &[&str]) {
    let err = stderr(o);
    assert_eq!(o.status.code(), Some(2), "stderr: {err}");
    assert!(!err.contains("panicked"), "panic: {err}");
    assert_eq!(err.trim_end().lines().count(), 1, "not one line: {err}");
    for n in needles {
        assert!(err.contains(n), "{n:?} not in {err:?}");
    }
}

/// A copy of the bundled data directory in a temporary directory.
pub fn scratch_data() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    copy_dir(&data_dir(), &dir.path().join("data"));
    dir
}

/// Copy the tree `from` to `to`.
pub fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let p = e.path();
        if p.is_dir() {
            copy_dir(&p, &to.join(e.file_name()));
        } else {
            std::fs::copy(&p, to.join(e.file_name())).unwrap();
        }
    }
}

/// One data row of a CSV text: its fields by column name, so tests name the column they
/// read and a reordered column cannot shift them. `row["f_p"]` is the field (a `String`);
/// it panics naming the column and the header's columns when there is no such column.
/// Derefs to the map from column name to field (`len`, `keys`, ...).
#[derive(Debug, Clone, PartialEq)]
pub struct Row(BTreeMap<String, String>);

impl std::ops::Index<&str> for Row {
    type Output = String;
    fn index(&self, name: &str) -> &String {
        self.0
            .get(name)
            .unwrap_or_else(|| panic!("no column {name:?} among {:?}", self.0.keys()))
    }
}

impl std::ops::Deref for Row {
    type Target = BTreeMap<String, String>;
    fn deref(&self) -> &Self::Target {
        &self.0
    }
}

/// The data rows of a CSV text whose first line is its header, read with the `csv` crate
/// (quoted fields included), each by column name. Panics on malformed CSV, a row whose
/// field count differs from the header's, or a column name given twice.
pub fn csv_rows(text: &str) -> Vec<Row> {
    let mut r = csv::Reader::from_reader(text.as_bytes());
    let header: Vec<String> = r.headers().unwrap().iter().map(String::from).collect();
    let names: std::collections::BTreeSet<&String> = header.iter().collect();
    assert_eq!(names.len(), header.len(), "a repeated column in {header:?}");
    r.records()
        .map(|rec| {
            let rec = rec.unwrap_or_else(|e| panic!("bad CSV: {e}\n{text}"));
            Row(header
                .iter()
                .cloned()
                .zip(rec.iter().map(String::from))
                .collect())
        })
        .collect()
}

/// Every file under `dir` by relative path, with its bytes (but the run's lock file,
/// which holds the writer's process id).
pub fn files(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    fn walk(base: &Path, d: &Path, out: &mut BTreeMap<String, Vec<u8>>) {
        for e in std::fs::read_dir(d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                walk(base, &p, out);
            } else if p.file_name() != Some(std::ffi::OsStr::new("lock")) {
                let rel = p.strip_prefix(base).unwrap().display().to_string();
                out.insert(rel, std::fs::read(&p).unwrap());
            }
        }
    }
    let mut out = BTreeMap::new();
    walk(dir, dir, &mut out);
    out
}

/// Write model v1's parameters as a fitted-model file `v1.toml` in `dir` (the fitted
/// model with these scores exactly as v1); returns its path as text.
pub fn v1_params_file(dir: &Path) -> String {
    let p = dir.join("v1.toml");
    std::fs::write(
        &p,
        "speed_exp = 1.0\nsense_exp = 1.0\nshare_exp = 1.0\nsense_floor = 0.0\n",
    )
    .unwrap();
    p.to_str().unwrap().to_string()
}

/// Train a paper-preset run of `episodes` episodes from `seed` into `dir` (with
/// `extra` options), asserting that it succeeds.
pub fn tiny_run(dir: &Path, episodes: u64, seed: u64, extra: &[&str]) {
    let (e, s) = (episodes.to_string(), seed.to_string());
    let mut args = vec!["train", "--preset", "paper", "--episodes", &e, "--seed", &s];
    args.extend_from_slice(extra);
    args.extend(["--out", dir.to_str().unwrap()]);
    let o = mixrl(&args);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
}

/// A command's output without the model it names: the `scored by model …` line of a
/// table, or the columns named `model` and `model_file` of a CSV (read as CSV, by
/// name). Two runs with different models that score alike compare equal this way.
pub fn without_model(text: &str) -> String {
    let mut rdr = csv::Reader::from_reader(text.as_bytes());
    let names = rdr.headers().cloned().unwrap_or_default();
    if !names.iter().any(|h| h == "model_file") {
        let kept: Vec<&str> = text
            .lines()
            .filter(|l| !l.starts_with("scored by model "))
            .collect();
        return kept.iter().map(|l| format!("{l}\n")).collect();
    }
    let keep: Vec<usize> = (0..names.len())
        .filter(|&i| names[i] != *"model" && names[i] != *"model_file")
        .collect();
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(keep.iter().map(|&i| &names[i])).unwrap();
    for rec in rdr.records() {
        let rec = rec.unwrap();
        w.write_record(keep.iter().map(|&i| &rec[i])).unwrap();
    }
    String::from_utf8(w.into_inner().unwrap()).unwrap()
}

/// `simulate --record` of one scripted episode into `dir`/ep.json.
pub fn record_episode(dir: &Path) -> PathBuf {
    let json = dir.join("ep.json");
    let o = mixrl(&[
        "simulate",
        "--team",
        "police1,police2",
        "--episodes",
        "1",
        "--record",
        json.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    json
}

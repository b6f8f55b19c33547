//! The capability-and-terrain database: terrains, robot types and their
//! per-terrain capabilities, maps and their terrain graph (petgraph), fleets and the
//! scenario config; loading and validation.
//!
//! This is the lowest layer: it uses only [`crate::error`]. Raw file rows are
//! deserialized with `deny_unknown_fields` and turned into validated types; the rest
//! of the crate only sees validated data. Every problem is reported as
//! `file:line: field: what is wrong`.
//!
//! ```
//! use mixrl::db::DataDir;
//! let data = DataDir::resolve(None).unwrap();
//! let db = data.database().unwrap();
//! let map = data.map("risman_plaza", &db).unwrap();
//! assert_eq!(db.robot(db.target()).name, "criminal");
//! assert_eq!(map.areas[0].name, "plaza");
//! ```

#![forbid(unsafe_code)]

mod capabilities;
mod csvio;
mod fleet;
mod graph;
mod map;
mod procgen;
mod scenario;
mod whatif;

use std::path::{Path, PathBuf};

pub use capabilities::{
    Capability, Database, RobotKind, RobotType, RobotTypeId, Solid, Terrain, TerrainId, TARGET,
};
pub use fleet::{valid_id, Fleet, FleetRobot};
pub use graph::{TerrainGraph, SEARCH_BYTES_PER_CELL};
pub use map::{Area, Cell, Grid, Map, Site, MAX_SIDE};
pub use procgen::{generated_map, Sketch, GENERATED_SIDE};
pub use scenario::{CaptureConfig, ModelConfig, Scenario, TeamConfig};
pub use whatif::{with_faults, Degradation, Fault, FaultSwitch, Field, Sweep};

use crate::error::{Error, Result};

/// Write `bytes` to `path` atomically: a temporary file in the same directory, synced,
/// then renamed over `path`, so an existing file is never left half-written.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    write_atomic_all(&[(path, bytes)])
}

/// Write several files as one step: every path is checked (a regular file or nothing, in
/// an existing directory), then every file is written to a synced temporary beside its
/// target, and only then are they renamed into place. A bad path or a failed write
/// leaves every target as it was.
pub fn write_atomic_all(files: &[(&Path, &[u8])]) -> Result<()> {
    for (path, _) in files {
        check_output_path(path)?;
    }
    let mut staged = Vec::with_capacity(files.len());
    for (path, bytes) in files {
        staged.push((stage(path, bytes)?, *path));
    }
    for (tmp, path) in staged {
        tmp.persist(path).map_err(|e| Error::Write {
            path: path.to_path_buf(),
            source: e.error,
        })?;
    }
    Ok(())
}

fn parent_dir(path: &Path) -> PathBuf {
    match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// Whether `path` can take an output file: nothing there or a regular file (renaming
/// over a symlink, a FIFO or a device node would destroy it; as root, `--out /dev/null`
/// would replace the device), in an existing directory. Checked before a command starts
/// its work, so that a bad path fails at once, before any output is written.
pub fn check_output_path(path: &Path) -> Result<()> {
    let err = |msg: &str| Error::Write {
        path: path.to_path_buf(),
        source: std::io::Error::other(msg.to_string()),
    };
    if let Ok(m) = std::fs::symlink_metadata(path) {
        if !m.file_type().is_file() {
            return Err(err(
                "not a regular file (a directory, symlink, FIFO or device); refusing to replace it",
            ));
        }
    }
    let dir = parent_dir(path);
    if !dir.is_dir() {
        return Err(err(&format!("no directory {}", dir.display())));
    }
    Ok(())
}

fn stage(path: &Path, bytes: &[u8]) -> Result<tempfile::NamedTempFile> {
    use std::io::Write;
    let write_err = |source| Error::Write {
        path: path.to_path_buf(),
        source,
    };
    let mut tmp = tempfile::Builder::new()
        .prefix(".mixrl-")
        .tempfile_in(parent_dir(path))
        .map_err(write_err)?;
    tmp.write_all(bytes).map_err(write_err)?;
    // tempfile creates 0600; a result file should get the usual 0644.
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let mode = std::fs::metadata(path).map_or(0o644, |m| m.permissions().mode() & 0o777);
        tmp.as_file()
            .set_permissions(std::fs::Permissions::from_mode(mode))
            .map_err(write_err)?;
    }
    tmp.as_file().sync_all().map_err(write_err)?;
    Ok(tmp)
}

pub(crate) use csvio::read_table as read_csv_table;

/// The data directory: `capabilities/`, `maps/`, `fleets/`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DataDir {
    root: PathBuf,
}

impl DataDir {
    /// Where data is read from: `explicit` if given, else `$MIXRL_DATA_DIR`, else
    /// `./data` when it holds `capabilities/terrains.csv`, else the `data/` directory
    /// of the source tree this binary was built from.
    pub fn resolve(explicit: Option<&Path>) -> Result<Self> {
        // Where the path came from, for the error: the option or the variable.
        let (root, from) = match explicit {
            Some(p) => (p.to_path_buf(), "--data-dir"),
            None => match std::env::var_os("MIXRL_DATA_DIR") {
                Some(p) => (PathBuf::from(p), "MIXRL_DATA_DIR"),
                None => {
                    let local = PathBuf::from("data");
                    if local.join("capabilities").join("terrains.csv").is_file() {
                        (local, "the data directory")
                    } else {
                        let built = Path::new(env!("CARGO_MANIFEST_DIR")).join("data");
                        (built, "the source tree's data directory (give --data-dir)")
                    }
                }
            },
        };
        if !root.is_dir() {
            return Err(Error::request(format!(
                "{from}: {} is not a directory",
                root.display()
            )));
        }
        Ok(Self { root })
    }

    /// The root directory.
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// Load the database from `capabilities/`.
    pub fn database(&self) -> Result<Database> {
        Database::load(&self.root.join("capabilities"))
    }

    /// Names of the bundled files in `sub` with extension `ext`, sorted.
    pub fn bundled(&self, sub: &str, ext: &str) -> Vec<String> {
        let mut names: Vec<String> = std::fs::read_dir(self.root.join(sub))
            .map(|rd| {
                rd.filter_map(|e| e.ok())
                    .map(|e| e.path())
                    .filter(|p| p.extension().is_some_and(|x| x == ext))
                    .filter_map(|p| p.file_stem().map(|s| s.to_string_lossy().into_owned()))
                    .collect()
            })
            .unwrap_or_default();
        names.sort();
        names
    }

    fn resolve_file(&self, what: &str, sub: &str, ext: &str, arg: &str) -> Result<PathBuf> {
        let looks_like_path =
            arg.contains('/') || arg.contains('\\') || arg.ends_with(&format!(".{ext}"));
        if looks_like_path {
            return Ok(PathBuf::from(arg));
        }
        let p = self.root.join(sub).join(format!("{arg}.{ext}"));
        if p.is_file() {
            Ok(p)
        } else {
            let names = self.bundled(sub, ext);
            let names = if names.is_empty() {
                "none".to_string()
            } else {
                names.join(", ")
            };
            Err(Error::request(format!(
                "--{what}: unknown {what} '{arg}' (bundled in {}: {names}; or give a path to a .{ext} file)",
                self.root.join(sub).display(),
            )))
        }
    }

    /// The path of map `arg`: a bundled name (`risman_plaza`) or a path.
    pub fn map_path(&self, arg: &str) -> Result<PathBuf> {
        self.resolve_file("map", "maps", "toml", arg)
    }

    /// The path of policy file `arg`: a bundled generalist's name (`generalist`, in
    /// `policies/`), a path, or a generalist run's directory (its `policy.safetensors`,
    /// the latest checkpoint's actor).
    pub fn policy_path(&self, arg: &Path) -> Result<PathBuf> {
        if arg.is_dir() {
            let file = arg.join("policy.safetensors");
            if file.is_file() {
                return Ok(file);
            }
            return Err(Error::request(format!(
                "--policy: {} holds no policy.safetensors (a generalist run, `train --generalist`, writes it at every checkpoint, and `train --resume DIR` again; a single-team run's policies are read with --run)",
                arg.display()
            )));
        }
        self.resolve_file("policy", "policies", "safetensors", &arg.to_string_lossy())
    }

    /// The path of fleet `arg`: a bundled name (`paper`) or a path.
    pub fn fleet_path(&self, arg: &str) -> Result<PathBuf> {
        self.resolve_file("fleet", "fleets", "csv", arg)
    }

    /// Load map `arg` (bundled name or path).
    pub fn map(&self, arg: &str, db: &Database) -> Result<Map> {
        Map::load(&self.map_path(arg)?, db)
    }

    /// Load fleet `arg` (bundled name or path).
    pub fn fleet(&self, arg: &str, db: &Database) -> Result<Fleet> {
        Fleet::load(&self.fleet_path(arg)?, db)
    }
}

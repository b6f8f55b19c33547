//! A run directory's files: the lock, the CSV files appended as the run goes, the copy of
//! the original config a resume compares with, and the temporaries a killed writer left.

#![forbid(unsafe_code)]

use std::fs::{File, OpenOptions};
use std::io::{BufWriter, Write};
use std::path::Path;

use crate::error::{DataError, Error, Result};
use crate::rl::checkpoint;

pub(super) const PROGRESS_CSV: &str = "progress.csv";
pub(super) const PROGRESS_HEADER: &str =
    "update,episode,step,agent,critic_loss,actor_loss,mean_q\n";

/// A generalist run's third CSV file: each episode's map and composition.
pub(super) const TASKS_CSV: &str = "tasks.csv";
pub(super) const TASKS_HEADER: &str = "episode,map,team\n";

/// The lock file of a run directory.
pub const LOCK_FILE: &str = "lock";

/// The run's `config.toml` as it was created (or last extended), under `checkpoints/`:
/// a resume compares the two.
pub const ORIGINAL_CONFIG: &str = "config.toml";

/// Under `checkpoints/`, while an `--extend-to` writes its two configs: the new target.
pub const EXTENDING: &str = "extending";

/// Refuse a `config.toml` that differs from the copy the run wrote at its creation
/// (`checkpoints/config.toml`, which must exist), naming the first changed key. The
/// one difference accepted is an `--extend-to` killed between its two writes: the
/// original's raised episode target, returned so that the resume finishes it.
/// [`check_unchanged`] of the run in `dir`: its `config.toml` against the copy the run
/// wrote at its creation (`checkpoints/config.toml`), for callers outside a resume (a
/// sweep skipping a finished entry, a collect).
pub fn check_config_unchanged(dir: &Path) -> Result<()> {
    let original = dir.join("checkpoints").join(ORIGINAL_CONFIG);
    check_unchanged(&original, &dir.join("config.toml")).map(|_| ())
}

pub(super) fn check_unchanged(original: &Path, current: &Path) -> Result<Option<u64>> {
    let orig = crate::error::read_to_string(original).map_err(|e| {
        let source = match e {
            Error::Read { source, .. } => source.to_string(),
            other => other.to_string(),
        };
        Error::from(DataError::new(
            original,
            None,
            "",
            format!("cannot read ({source}): the run's original config, which every resume checks config.toml against"),
        ))
    })?;
    let now = crate::error::read_to_string(current)?;
    if orig == now {
        return Ok(None);
    }
    let parse = |t: &str| t.parse::<toml::Table>().unwrap_or_default();
    let (a, b) = (parse(&orig), parse(&now));
    if let Some(target) = interrupted_extension(&a, &b) {
        // Only with the marker the extension wrote first: else config.toml's target was
        // lowered by hand, which no resume follows silently.
        let marker = original.with_file_name(EXTENDING);
        let marked = crate::error::read_to_string(&marker).ok();
        if marked.as_deref().map(str::trim) == Some(target.to_string().as_str()) {
            return Ok(Some(target));
        }
    }
    let key = first_difference(&a, &b, "").unwrap_or_else(|| "(formatting)".into());
    Err(DataError::new(
        current,
        None,
        &key,
        "changed since the run was created (checkpoints/config.toml has the original); a resumed run must keep its config, except the episode target: `mixrl train --resume DIR --extend-to N`",
    )
    .into())
}

/// The original's raised episode target when the two configs differ in `run.episodes`
/// alone and the original's is the larger: an `--extend-to` (which writes the original
/// first) killed before its second write.
fn interrupted_extension(original: &toml::Table, current: &toml::Table) -> Option<u64> {
    let episodes = |t: &toml::Table| t.get("run")?.get("episodes")?.as_integer();
    let (a, b) = (episodes(original)?, episodes(current)?);
    let mut same = current.clone();
    if let Some(toml::Value::Table(run)) = same.get_mut("run") {
        run.insert("episodes".into(), toml::Value::Integer(a));
    }
    (a > b && &same == original).then_some(a as u64)
}

/// The first key (dotted) whose value differs between two TOML tables.
fn first_difference(a: &toml::Table, b: &toml::Table, prefix: &str) -> Option<String> {
    let mut keys: Vec<&String> = a.keys().chain(b.keys()).collect();
    keys.sort();
    keys.dedup();
    for k in keys {
        let name = if prefix.is_empty() {
            k.clone()
        } else {
            format!("{prefix}.{k}")
        };
        match (a.get(k), b.get(k)) {
            (Some(toml::Value::Table(x)), Some(toml::Value::Table(y))) => {
                if let Some(d) = first_difference(x, y, &name) {
                    return Some(d);
                }
            }
            (x, y) if x != y => return Some(name),
            _ => {}
        }
    }
    None
}

/// Remove the temporary files (`.mixrl-*`) a killed writer left in a run directory and
/// its checkpoints; only names of that pattern are touched.
pub(super) fn remove_stray_temporaries(dir: &Path) {
    let root = dir.join("checkpoints");
    let mut dirs = vec![dir.to_path_buf(), root.clone()];
    dirs.extend(
        checkpoint::checkpoint_names(&root)
            .into_iter()
            .map(|n| root.join(n)),
    );
    for d in dirs {
        if let Ok(entries) = std::fs::read_dir(&d) {
            for e in entries.flatten() {
                let is_temp = e
                    .file_name()
                    .to_str()
                    .is_some_and(|n| n.starts_with(".mixrl-"));
                if is_temp && e.path().is_file() {
                    let _ = std::fs::remove_file(e.path());
                }
            }
        }
    }
}

/// Take `dir`'s exclusive writer lock (creating `dir/lock`), or fail at once naming the
/// process that holds it. The lock file holds the holder's process id.
pub fn lock_run_dir(dir: &Path) -> Result<File> {
    let path = dir.join(LOCK_FILE);
    refuse_link(&path)?;
    let mut f = open_own(
        OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false),
        &path,
    )?;
    match f.try_lock() {
        Ok(()) => {}
        Err(std::fs::TryLockError::WouldBlock) => {
            let holder = std::fs::read_to_string(&path).unwrap_or_default();
            let holder = holder.trim();
            return Err(Error::request(format!(
                "{}: another mixrl process is writing this run{} (it holds {}); wait for it or stop it",
                dir.display(),
                if holder.is_empty() {
                    String::new()
                } else {
                    format!(", pid {holder}")
                },
                path.display()
            )));
        }
        Err(std::fs::TryLockError::Error(e)) => return Err(io_write(&path)(e)),
    }
    f.set_len(0).map_err(io_write(&path))?;
    writeln!(f, "{}", std::process::id()).map_err(io_write(&path))?;
    f.flush().map_err(io_write(&path))?;
    Ok(f)
}

pub(super) fn io_write(path: &Path) -> impl FnOnce(std::io::Error) -> Error + '_ {
    move |source| Error::Write {
        path: path.to_path_buf(),
        source,
    }
}

/// Refuse `path` if it is a symbolic link: a run's files are opened for writing, and a
/// link planted in a run directory would make the run write (or truncate) its target.
pub(super) fn refuse_link(path: &Path) -> Result<()> {
    match std::fs::symlink_metadata(path) {
        Ok(m) if m.file_type().is_symlink() => Err(DataError::new(
            path,
            None,
            "",
            "is a symbolic link; a run's files are never written through one",
        )
        .into()),
        _ => Ok(()),
    }
}

/// Open one of a run's own files with `opts`: never through a symbolic link (the open
/// itself refuses one, `O_NOFOLLOW`, so a link planted after [`refuse_link`] looked is
/// refused too), and never a file with other hard links (writing it would change the
/// other names' file: a backup made with `cp -al`, a planted victim).
pub(super) fn open_own(opts: &mut OpenOptions, path: &Path) -> Result<File> {
    use std::os::unix::fs::OpenOptionsExt;
    let f = opts
        .custom_flags(libc::O_NOFOLLOW)
        .open(path)
        .map_err(io_write(path))?;
    refuse_hard_links(path, &f.metadata().map_err(io_write(path))?)?;
    Ok(f)
}

/// Refuse a regular file `path` (its metadata `meta`) that another hard link shares:
/// writing it would change the other names' file. (A directory's link count counts its
/// subdirectories: the open refuses a directory.)
pub(super) fn refuse_hard_links(path: &Path, meta: &std::fs::Metadata) -> Result<()> {
    use std::os::unix::fs::MetadataExt;
    if meta.is_file() && meta.nlink() > 1 {
        return Err(DataError::new(
            path,
            None,
            "",
            format!("has {} hard links; a run's files are never written where another name shares them (copy the run with cp -a, not cp -al)", meta.nlink()),
        )
        .into());
    }
    Ok(())
}

pub(super) fn open_append(path: &Path) -> Result<BufWriter<File>> {
    refuse_link(path)?;
    Ok(BufWriter::new(open_own(
        OpenOptions::new().append(true),
        path,
    )?))
}

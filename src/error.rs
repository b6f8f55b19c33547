//! The crate's error type. Every error that comes from input names where it came
//! from: `file:line: field: what is wrong` (or `file:line:col` inside a map grid).

#![forbid(unsafe_code)]

use std::fmt;
use std::path::{Path, PathBuf};

/// Result with the crate's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// A problem in an input file, located as precisely as the format allows.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DataError {
    /// The file, as the user named it (or a label such as `<string>`).
    pub path: PathBuf,
    /// 1-based line in the file, when known.
    pub line: Option<usize>,
    /// 1-based column in the line, when known (map grids).
    pub col: Option<usize>,
    /// The field (CSV column, TOML key) at fault; empty when the problem is the whole file.
    pub field: String,
    /// What is wrong, lower case, no trailing period.
    pub message: String,
}

impl DataError {
    /// A problem at `path:line` in `field`.
    pub fn new(
        path: impl AsRef<Path>,
        line: Option<usize>,
        field: impl Into<String>,
        message: impl Into<String>,
    ) -> Self {
        Self {
            path: path.as_ref().to_path_buf(),
            line,
            col: None,
            field: field.into(),
            message: message.into(),
        }
    }

    /// The same error at column `col`.
    pub fn at_col(mut self, col: usize) -> Self {
        self.col = Some(col);
        self
    }
}

impl fmt::Display for DataError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.path.display())?;
        if let Some(line) = self.line {
            write!(f, ":{line}")?;
            if let Some(col) = self.col {
                write!(f, ":{col}")?;
            }
        }
        if !self.field.is_empty() {
            write!(f, ": {}", self.field)?;
        }
        write!(f, ": {}", self.message)
    }
}

impl std::error::Error for DataError {}

/// Every error of the crate.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A file could not be read.
    #[error("{}: cannot read: {source}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// A file could not be written.
    #[error("{}: cannot write: {source}", path.display())]
    Write {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// An input file is malformed or inconsistent.
    #[error(transparent)]
    Data(#[from] DataError),
    /// A request that cannot be served as asked (unknown area, size out of range, ...).
    /// The string names the option at fault, e.g. `--size: 7 is outside 1..=4`.
    #[error("{0}")]
    Request(String),
}

impl Error {
    /// Shorthand for [`Error::Request`].
    pub fn request(msg: impl Into<String>) -> Self {
        Error::Request(msg.into())
    }
}

/// The most bytes any input file may hold (text or binary): 256 MiB. A larger file is
/// refused from its size, anything else that is not a regular file after at most this
/// many bytes; devices (`/dev/zero`) and named pipes are refused before they are opened.
pub const MAX_INPUT_BYTES: u64 = 1 << 28;

/// Read a whole file to a string, naming it on failure; at most [`MAX_INPUT_BYTES`].
pub fn read_to_string(path: &Path) -> Result<String> {
    let bytes = read_bytes(path)?;
    String::from_utf8(bytes).map_err(|_| Error::Read {
        path: path.to_path_buf(),
        source: std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            "stream did not contain valid UTF-8",
        ),
    })
}

/// Read a whole file's bytes, naming it on failure; at most [`MAX_INPUT_BYTES`], so a
/// huge file is refused from its size; a device or a named pipe is refused unopened.
pub fn read_bytes(path: &Path) -> Result<Vec<u8>> {
    read_bytes_up_to(path, MAX_INPUT_BYTES)
}

/// A whole regular file's bytes, however large (checkpoints, policy files: their size
/// is bounded by the memory checks of what they hold); anything else (a device, a pipe,
/// a directory) is refused before a byte is read.
pub fn read_regular(path: &Path) -> Result<Vec<u8>> {
    use std::io::Read;
    let mut bytes = Vec::new();
    open_regular(path)?
        .read_to_end(&mut bytes)
        .map_err(|source| Error::Read {
            path: path.to_path_buf(),
            source,
        })?;
    Ok(bytes)
}

/// A regular file opened for reading (to stream a file that may be long, such as a
/// run's episodes.csv); a device, a pipe or a directory is refused before it is opened.
pub fn open_regular(path: &Path) -> Result<std::fs::File> {
    let fail = |source| Error::Read {
        path: path.to_path_buf(),
        source,
    };
    let meta = std::fs::metadata(path).map_err(fail)?;
    if !meta.is_file() {
        return Err(fail(std::io::Error::other("not a regular file")));
    }
    note_input(path, &meta)?;
    std::fs::File::open(path).map_err(fail)
}

/// The files this process has read through this module, as (device, inode): a
/// command's output that would replace one of its own inputs is refused at the edge
/// ([`is_input`]), before the input is lost.
static INPUTS: std::sync::Mutex<Vec<(u64, u64)>> = std::sync::Mutex::new(Vec::new());

/// The existing files this process was told it will write ([`plan_outputs`]), as
/// (device, inode): reading one of them as an input is refused at once, before the
/// command's work, rather than when the output is written.
static OUTPUTS: std::sync::Mutex<Vec<(u64, u64)>> = std::sync::Mutex::new(Vec::new());

/// Record the files a command will write (those that exist), so that naming one of
/// them as an input too fails when it is read, before any work.
pub fn plan_outputs(paths: &[&Path]) {
    use std::os::unix::fs::MetadataExt;
    let Ok(mut v) = OUTPUTS.lock() else {
        return;
    };
    for p in paths {
        if let Ok(meta) = std::fs::metadata(p) {
            v.push((meta.dev(), meta.ino()));
        }
    }
}

fn note_input(path: &Path, meta: &std::fs::Metadata) -> Result<()> {
    use std::os::unix::fs::MetadataExt;
    let key = (meta.dev(), meta.ino());
    if OUTPUTS.lock().is_ok_and(|v| v.contains(&key)) {
        return Err(Error::request(format!(
            "{}: is one of this command's inputs and is named as its output too; refused before any work, as writing the output there would destroy it (name another file)",
            path.display()
        )));
    }
    if let Ok(mut v) = INPUTS.lock() {
        if !v.contains(&key) {
            v.push(key);
        }
    }
    Ok(())
}

/// Whether `path` is a file this process has read as an input (by any name: a link,
/// another spelling of the path).
pub fn is_input(path: &Path) -> bool {
    use std::os::unix::fs::MetadataExt;
    let Ok(meta) = std::fs::metadata(path) else {
        return false;
    };
    INPUTS
        .lock()
        .map(|v| v.contains(&(meta.dev(), meta.ino())))
        .unwrap_or(false)
}

/// Refuse an output path that is one of this process's inputs (by any name), with the
/// path named: writing there would destroy what the command read.
pub fn refuse_input_as_output(path: &Path) -> Result<()> {
    if is_input(path) {
        return Err(Error::request(format!(
            "{}: is one of this command's inputs; writing the output there would destroy it (name another file)",
            path.display()
        )));
    }
    Ok(())
}

/// Refuse an output directory given as a symbolic link (`flag` names the option): runs,
/// sweeps and reports are written only into the directory named, never through a link
/// to somewhere else.
pub fn refuse_linked_dir(flag: &str, dir: &Path) -> Result<()> {
    // `missing/../L` reaches L only once `missing` is made: no check sees through it.
    let mut prefix = std::path::PathBuf::new();
    for c in dir.components() {
        if c == std::path::Component::ParentDir
            && !prefix.as_os_str().is_empty()
            && std::fs::symlink_metadata(&prefix).is_err()
        {
            return Err(Error::request(format!(
                "{flag}: {} climbs out of {} with '..', which does not exist yet; give the directory without '..'",
                dir.display(),
                prefix.display()
            )));
        }
        prefix.push(c);
    }
    // `L/` would resolve the link: its components drop the trailing slash.
    let plain: std::path::PathBuf = dir.components().collect();
    let linked = std::fs::symlink_metadata(&plain).is_ok_and(|m| m.file_type().is_symlink());
    if linked {
        return Err(Error::request(format!(
            "{flag}: {} is a symbolic link; give the directory itself (outputs are never written through a link)",
            dir.display()
        )));
    }
    Ok(())
}

/// [`read_bytes`] with the bound `limit`.
pub fn read_bytes_up_to(path: &Path, limit: u64) -> Result<Vec<u8>> {
    use std::io::Read;
    let fail = |source| Error::Read {
        path: path.to_path_buf(),
        source,
    };
    let too_big = || {
        fail(std::io::Error::other(format!(
            "larger than the {limit}-byte limit of an input file"
        )))
    };
    // Before opening: opening a named pipe waits for a writer, for ever if none comes.
    let kind = std::fs::metadata(path).map_err(fail)?.file_type();
    {
        use std::os::unix::fs::FileTypeExt;
        if kind.is_fifo() || kind.is_socket() {
            let what = "a named pipe or socket, which can block for ever: give a regular file";
            return Err(fail(std::io::Error::other(what)));
        }
        if kind.is_char_device() || kind.is_block_device() {
            let what = "a device, not a file: give a regular file";
            return Err(fail(std::io::Error::other(what)));
        }
    }
    let file = std::fs::File::open(path).map_err(fail)?;
    let meta = file.metadata().map_err(fail)?;
    note_input(path, &meta)?;
    if meta.is_dir() {
        return Err(fail(std::io::Error::other("is a directory")));
    }
    if meta.is_file() && meta.len() > limit {
        return Err(too_big());
    }
    let mut bytes = Vec::new();
    file.take(limit + 1).read_to_end(&mut bytes).map_err(fail)?;
    if bytes.len() as u64 > limit {
        return Err(too_big());
    }
    Ok(bytes)
}

/// 1-based line and column of byte offset `pos` in `text`.
pub fn line_col(text: &str, pos: usize) -> (usize, usize) {
    let pos = pos.min(text.len());
    let before = &text[..pos];
    let line = before.matches('\n').count() + 1;
    let col = before.rfind('\n').map_or(pos, |nl| pos - nl - 1) + 1;
    (line, col)
}

/// One of the library's named choices (a `clap::ValueEnum`: criminal controller,
/// preset, prior, police script, model, …) read from its name as the CLI spells it,
/// aliases included; otherwise an error naming `what` and every accepted name. The one
/// parser of these names for the library, sweeps' manifests and the Python binding.
pub fn parse_choice<T: clap::ValueEnum>(what: &str, s: &str) -> Result<T> {
    T::from_str(s, false).map_err(|_| {
        let names: Vec<String> = T::value_variants()
            .iter()
            .filter_map(|v| v.to_possible_value())
            .map(|p| format!("'{}'", p.get_name()))
            .collect();
        Error::request(format!("{what}: '{s}' is not one of {}", names.join(", ")))
    })
}

/// The name of a named choice (its `clap::ValueEnum` name), as every output writes it.
pub fn choice_name<T: clap::ValueEnum>(v: &T) -> String {
    v.to_possible_value()
        .map_or_else(String::new, |p| p.get_name().to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn display_names_file_line_col_and_field() {
        let e = DataError::new("data/maps/a.toml", Some(14), "grid", "unknown glyph 'x'").at_col(7);
        assert_eq!(
            e.to_string(),
            "data/maps/a.toml:14:7: grid: unknown glyph 'x'"
        );
        let e = DataError::new("f.csv", None, "", "empty file");
        assert_eq!(e.to_string(), "f.csv: empty file");
    }

    #[test]
    fn reads_are_bounded_and_refuse_what_is_not_a_file() {
        let dir = tempfile::tempdir().unwrap();
        let f = dir.path().join("f.csv");
        std::fs::write(&f, "abcdef").unwrap();
        assert_eq!(read_bytes_up_to(&f, 6).unwrap(), b"abcdef");
        let e = read_bytes_up_to(&f, 5).unwrap_err().to_string();
        assert!(e.contains("f.csv") && e.contains("5-byte limit"), "{e}");
        let zero = Path::new("/dev/zero");
        let e = read_bytes_up_to(zero, 1000).unwrap_err().to_string();
        assert!(e.contains("/dev/zero: cannot read: a device"), "{e}");
        let e = read_regular(zero).unwrap_err().to_string();
        assert!(e.contains("not a regular file"), "{e}");
        let e = read_to_string(dir.path()).unwrap_err().to_string();
        assert!(e.contains("is a directory"), "{e}");
        std::fs::write(&f, [0xff, 0xfe]).unwrap();
        let e = read_to_string(&f).unwrap_err().to_string();
        assert!(
            e.contains("f.csv: cannot read") && e.contains("UTF-8"),
            "{e}"
        );
    }

    #[test]
    fn line_col_counts_from_one() {
        let t = "ab\ncde\nf";
        assert_eq!(line_col(t, 0), (1, 1));
        assert_eq!(line_col(t, 4), (2, 2));
        assert_eq!(line_col(t, 7), (3, 1));
    }
}

//! Copies the project's bundled data (`../data`: capabilities, maps, fleets) into the
//! Python package (`mixrl/data`, not in git), so that maturin puts it in the wheel and an
//! installed wheel reads its own copy (`importlib.resources`), without the checkout.

use std::fs;
use std::io;
use std::path::Path;

fn copy_tree(from: &Path, to: &Path) -> io::Result<()> {
    fs::create_dir_all(to)?;
    for entry in fs::read_dir(from)? {
        let entry = entry?;
        let (src, dst) = (entry.path(), to.join(entry.file_name()));
        if entry.file_type()?.is_dir() {
            copy_tree(&src, &dst)?;
        } else {
            fs::copy(&src, &dst)?;
        }
    }
    Ok(())
}

fn main() {
    let here = Path::new(env!("CARGO_MANIFEST_DIR"));
    let (from, to) = (here.join("../data"), here.join("mixrl/data"));
    println!("cargo:rerun-if-changed={}", from.display());
    if to.exists() {
        fs::remove_dir_all(&to).expect("removing the old python/mixrl/data");
    }
    copy_tree(&from, &to).expect("copying data/ into python/mixrl/data");
}

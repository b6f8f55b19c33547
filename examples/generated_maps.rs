//! Write the generalist's generated training maps as map files, to look at them or run
//! them (`mixrl simulate --map DIR/gen-0000.toml --svg gen.svg`).
//!
//! `cargo run --release --example generated_maps -- DIR [count] [first_seed]`
//! (defaults: 8 maps from seed 0; the generalist trains on seeds 0..GENERATED_MAPS).

use mixrl::db::{generated_map, DataDir, Sketch};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let dir = std::path::PathBuf::from(
        args.get(1)
            .ok_or("usage: generated_maps DIR [count] [first_seed]")?,
    );
    let count: u64 = args.get(2).map_or(Ok(8), |a| a.parse())?;
    let first: u64 = args.get(3).map_or(Ok(0), |a| a.parse())?;
    let db = DataDir::resolve(None)?.database()?;
    std::fs::create_dir_all(&dir)?;
    for seed in first..first + count {
        let name = format!("gen-{seed:04}");
        let map = generated_map(&db, seed, &name)?;
        let path = dir.join(format!("{name}.toml"));
        mixrl::db::write_atomic(&path, Sketch::of_map(&map, &db).to_toml().as_bytes())?;
        println!("{}", path.display());
    }
    Ok(())
}

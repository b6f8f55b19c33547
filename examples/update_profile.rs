//! Run MADDPG updates at the PyTorch reference's shapes in a loop (for profilers).
//! `cargo run --release --example update_profile -- [updates] [obs_len]`
use mixrl::rl::{Batch, Maddpg, MaddpgConfig};
use rand::{Rng, SeedableRng};

fn main() {
    let mut args = std::env::args().skip(1);
    let updates: usize = args.next().map_or(200, |s| s.parse().expect("updates"));
    let obs_len: usize = args.next().map_or(20, |s| s.parse().expect("obs_len"));
    let (agents, act, n) = (5usize, 2usize, 1024usize);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    let mut m = Maddpg::new(agents, obs_len, act, &MaddpgConfig::default(), &mut rng);
    let mut f = |k: usize| {
        (0..k)
            .map(|_| rng.random_range(-1.0f32..1.0))
            .collect::<Vec<f32>>()
    };
    let b = Batch {
        len: n,
        obs: f(n * agents * obs_len),
        act: f(n * agents * act),
        rew: f(n * agents),
        next_obs: f(n * agents * obs_len),
        not_done: vec![1.0; n],
    };
    let t = std::time::Instant::now();
    for _ in 0..updates {
        m.update(&b);
    }
    let s = t.elapsed().as_secs_f64();
    println!(
        "{updates} updates in {s:.2} s: {:.1} updates/s",
        updates as f64 / s
    );
}

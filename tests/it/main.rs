//! One integration-test binary (so the crate is linked once): CLI tests on the built
//! binary, bad-input tests, property tests and the README example.

mod attack;
mod attack4;
mod bad_input;
mod calibrate;
mod cli;
mod gen;
mod generalist;
mod generalist_run;
mod goldens;
mod hostile;
mod hostile_options;
mod layering;
mod mappo;
mod plan;
mod presets;
mod props;
mod readme;
mod replay;
mod sim;
mod stats;
mod story;
mod train;
mod util;
mod whatif;

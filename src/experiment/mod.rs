//! Experiments over the layers below (`rl`, `analysis`): a run request turned into a
//! validated run configuration; train → evaluate → record as one function used by
//! `reproduce`, `sweep run` and the tests; evaluation summaries computed once; the
//! paper's experiment with its conditions, tables and report. The CLI parses options
//! into these requests and prints what comes back.

#![forbid(unsafe_code)]

mod assignments;
mod compare;
mod faults;
mod fit;
mod general_report;
mod generalist;
mod maps;
mod model_jobs;
mod progress;
mod references;
mod reproduce;
mod runs;
mod simulate;
mod sweep;
mod validate;

pub use assignments::{judge_assignments, AssignmentCase, AssignmentRequest, Candidate, Verdict};
pub use compare::{compare_run, CompareRequest, RunComparison};
pub use faults::{fault_study, FaultCase, FaultOutcome, FaultRow};
pub use fit::{
    leave_one_map_out, leave_one_map_out_with, map_outcomes, map_samples, outcomes_to_csv,
    parse_outcomes, HeldOut, MapOutcome, SampleArea, OUTCOMES_HEADER,
};
pub use general_report::{generalist_report_files, map_family};
pub use generalist::{
    evaluate_generalist, evaluate_policy_file, generalist_setup, generalist_setup_with,
    policy_run_config, validate_with_policy, CompositionCapture, GeneralistSetup, PolicyEnvRequest,
    PolicyEval, PolicyEvalRequest, PolicyValidation, SetupOptions, TrainingFaults,
    GENERALIST_SIZES, GENERALIST_TYPES, HELD_OUT_FRACTION, HELD_OUT_MAP, SPLIT_SEED, TRAIN_MAPS,
};
pub use maps::{pooled, pooled_improvements, Pooled, PooledImprovement, POOLED_PAIRS};
pub use model_jobs::{
    fit_on_maps, scenario_sim_config, simulate_map_outcomes, validate_targets, validation_targets,
    AreaValidation, ModelFit, ValidationPlan, ValidationPolice, ValidationTarget,
};
pub use progress::{ProgressSummary, TrainingProgress};
pub use references::{generalist_references, summarize_references, ReferenceRow, ReferenceSummary};
pub use reproduce::{
    report_results, reproduce, results_metrics, seed_metrics, select_conditions, training_metrics,
    write_generalist_report, write_report, ReproduceRequest, PAPER, QUICK_CONFIG,
    QUICK_MATD3_CONFIG,
};
pub use runs::{
    evaluate_run, generalist_run_config, outcome_stats, run_config, summarize, train_run,
    EvalSummary, GeneralistRunRequest, OutcomeStats, PreparedRun, RunRequest, RunResult,
};
pub use simulate::{simulate, Learned, SimulateRequest, Simulation};
pub use sweep::{
    collect_results, plan_sweep, read_manifest, run_sweep_entry, shell_line, slurm_script,
    EntryOutcome, SlurmOptions, SweepEntry, SweepPlan, MANIFEST_HEADER, SWEEP_RESULT,
};
pub use validate::{
    best_compositions, noise_ceiling, rescore, top1_agrees, validate_model, validation_stats,
    Interval, ValidationRow, ValidationStats,
};

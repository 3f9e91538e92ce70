//! The integration tests, linked once: every area of the tool is a module here, so that arrow,
//! parquet and mcap are linked into one test binary instead of one per file. Run one area with
//! `cargo test --test tests <module>::`, for example `cargo test --test tests resume::`.

mod common;

mod analyse_cli;
mod architecture;
mod byte_identity;
mod cluster;
mod compact_genes;
mod damaged_inputs;
mod documents;
mod environments;
mod evaluation;
mod evolve_cli;
mod export;
mod function_tasks;
mod fuzz_log_reader;
mod gradient_learners;
mod gymnasium_bridge;
mod gymnasium_golden;
mod hybrid;
mod learners_on_gymnasium;
mod learners_together;
mod log_digests;
mod mfea_engine;
mod mutations;
mod newcomer;
mod observation_normalisation;
mod old_logs;
mod pipeline_files;
mod python_package;
mod reliability;
mod replay_cli;
mod replay_memory;
mod resume;
mod see_it;
mod simulate_cli;
mod slurm;
mod task_specs;
mod tensorboard;
mod transfer_algorithms;
mod unified_layout;

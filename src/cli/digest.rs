//! `mfea-rl digest`: each log's SHA-256 with its run, in the format `sha256sum -c` checks.

use std::io::Write;
use std::path::PathBuf;

use anyhow::Context;
use clap::Args;
use mfea_rl::log::{file_sha256, read_header};
use mfea_rl::replay::find_logs;

/// Print the SHA-256 of every evolve log (or of every one below a folder) in `sha256sum`'s
/// format, each after a comment line naming its run: pipeline, experiment, run and fingerprint.
/// A log's bytes are a function of its pipeline and seed, so `mfea-rl digest out/study >
/// study.sha256` lists what anyone running the same pipeline gets, and `sha256sum -c
/// study.sha256` checks a copy of the study against it.
#[derive(Debug, Args)]
pub struct DigestCommand {
    /// Evolve logs, or folders searched for them (a run folder, a pipeline's output folder).
    #[arg(required = true)]
    paths: Vec<PathBuf>,
}

impl DigestCommand {
    pub fn run(self) -> anyhow::Result<()> {
        let mut logs = Vec::new();
        for path in &self.paths {
            logs.extend(find_logs(path)?);
        }
        let mut out = std::io::stdout().lock();
        for log in &logs {
            let header = read_header(log)?;
            let fingerprint = header.to_proto()?.fingerprint;
            let (sha256, _) = file_sha256(log)?;
            let name = log.to_str().with_context(|| format!("`{}` is not a UTF-8 path", log.display()))?;
            writeln!(
                out,
                "# {} / {} run {}, fingerprint {fingerprint}",
                header.pipeline, header.experiment, header.run_index
            )?;
            writeln!(out, "{}", sha256sum_line(&sha256, name))?;
        }
        Ok(())
    }
}

/// One line of `sha256sum`'s output: a name holding a backslash or a line break is escaped,
/// and the line then starts with a backslash, as GNU `sha256sum` writes and reads it.
fn sha256sum_line(sha256: &str, name: &str) -> String {
    if name.contains(['\\', '\n', '\r']) {
        let escaped = name.replace('\\', "\\\\").replace('\n', "\\n").replace('\r', "\\r");
        format!("\\{sha256}  {escaped}")
    } else {
        format!("{sha256}  {name}")
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn a_name_with_a_backslash_or_line_break_is_escaped_as_sha256sum_does() {
        assert_eq!(super::sha256sum_line("ab", "out/x/evolve.mcap"), "ab  out/x/evolve.mcap");
        assert_eq!(super::sha256sum_line("ab", "a\\b\nc"), "\\ab  a\\\\b\\nc");
    }
}

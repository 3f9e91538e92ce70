//! Progress for `evolve` and `pipeline`: generations done, ETA and the current best per task.
//! On a terminal, a bar; in a pipe (CI, a Slurm log, `| tee`), a plain line at most every 30
//! seconds (`MFEA_RL_PROGRESS_SECONDS` sets another interval), so a long run is never silent.

use std::io::IsTerminal;
use std::sync::Mutex;
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use mfea_rl::engine::{Event, Observer};
use mfea_rl::pipeline::RunWatch;

/// When the last plain progress line was printed (by any run of this process).
static LAST_LINE: Mutex<Option<Instant>> = Mutex::new(None);

/// The least time between two plain progress lines.
fn line_interval() -> Duration {
    let seconds = std::env::var("MFEA_RL_PROGRESS_SECONDS").ok().and_then(|v| v.parse::<f64>().ok());
    Duration::from_secs_f64(seconds.filter(|s| s.is_finite() && *s >= 0.0).unwrap_or(30.0))
}

/// A bar over `total` generations (of one run, or of every run of a pipeline).
pub fn generation_bar(total: u64, quiet: bool) -> ProgressBar {
    if quiet {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::stderr());
    bar.set_style(
        ProgressStyle::with_template(
            "{prefix} [{bar:25}] {pos}/{len} generations, {elapsed} elapsed, ETA {eta}\n  best: {wide_msg}",
        )
        .expect("a valid template")
        .progress_chars("=> "),
    );
    bar
}

/// Moves a bar as one run's generations complete; runs side by side each move it by their own
/// progress.
pub struct GenerationProgress<'a> {
    bar: &'a ProgressBar,
    tasks: Vec<String>,
    /// Generations of this run already counted on the bar.
    counted: u64,
    /// Not quiet, and stderr is no terminal: plain lines, at most one per interval, instead
    /// of the bar.
    plain: Option<Duration>,
}

impl<'a> GenerationProgress<'a> {
    pub fn new(bar: &'a ProgressBar, tasks: Vec<String>, quiet: bool) -> Self {
        let plain = (!quiet && !std::io::stderr().is_terminal()).then(line_interval);
        Self { bar, tasks, counted: 0, plain }
    }

    /// A plain line, if the last one is old enough.
    fn line(&self, best: &str, interval: Duration) {
        let mut last = LAST_LINE.lock().unwrap_or_else(|p| p.into_inner());
        if last.is_some_and(|at| at.elapsed() < interval) {
            return;
        }
        *last = Some(Instant::now());
        let (done, total) = (self.bar.position(), self.bar.length().unwrap_or(0));
        let elapsed = self.bar.elapsed().as_secs_f64();
        eprintln!(
            "progress: {}: {done}/{total} generations, {elapsed:.0} s elapsed; best: {best}",
            self.bar.prefix()
        );
    }

    fn advance_to(&mut self, generations: u64) {
        if generations > self.counted {
            self.bar.inc(generations - self.counted);
            self.counted = generations;
        }
    }
}

impl RunWatch for GenerationProgress<'_> {
    /// Counts the rest of the run's `limit` generations as done (it ended early, or had run before).
    fn complete(&mut self, limit: u64) {
        self.advance_to(limit);
    }
}

impl Observer for GenerationProgress<'_> {
    fn observe(&mut self, event: Event<'_>) -> mfea_rl::Result<()> {
        let Event::Generation(event) = event else { return Ok(()) };
        self.advance_to(event.generation as u64);
        let best: Vec<String> =
            event.best.iter().zip(&self.tasks).map(|(b, t)| format!("{t} {:.1}", b.fitness)).collect();
        self.bar.set_message(best.join(", "));
        if let Some(interval) = self.plain {
            self.line(&best.join(", "), interval);
        }
        Ok(())
    }
}

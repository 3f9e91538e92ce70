//! Progress bars for `evolve` and `pipeline`: generations done, ETA and the current best per
//! task. Drawn on a terminal only; in a pipe or CI they stay silent.

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use mfea_rl::engine::{Event, Observer};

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
}

impl<'a> GenerationProgress<'a> {
    pub fn new(bar: &'a ProgressBar, tasks: Vec<String>) -> Self {
        Self { bar, tasks, counted: 0 }
    }

    /// Counts the rest of the run's `limit` generations as done (it ended early, or had run before).
    pub fn complete(&mut self, limit: u64) {
        self.advance_to(limit);
    }

    fn advance_to(&mut self, generations: u64) {
        if generations > self.counted {
            self.bar.inc(generations - self.counted);
            self.counted = generations;
        }
    }
}

impl Observer for GenerationProgress<'_> {
    fn observe(&mut self, event: Event<'_>) -> mfea_rl::Result<()> {
        let Event::Generation(event) = event else { return Ok(()) };
        self.advance_to(event.generation as u64);
        let best: Vec<String> =
            event.best.iter().zip(&self.tasks).map(|(b, t)| format!("{t} {:.1}", b.fitness)).collect();
        self.bar.set_message(best.join(", "));
        Ok(())
    }
}

//! Progress bars on stderr (indicatif), hidden when stderr is not a terminal.

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

/// A bar counting instance-steps.
pub fn steps_bar(label: &str, total: u64) -> ProgressBar {
    let bar = ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::stderr());
    bar.set_style(
        ProgressStyle::with_template(
            "{prefix} [{bar:30}] {percent:>3}% {human_pos}/{human_len} instance-steps, {per_sec}, eta {eta}",
        )
        .expect("valid template")
        .progress_chars("=> "),
    );
    bar.set_prefix(label.to_string());
    bar
}

/// How `mrasweep run` reports progress.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum ProgressMode {
    /// The bar on a terminal, JSON Lines otherwise (a batch log, e.g. Slurm's).
    Auto,
    Bar,
    /// One JSON object per finished batch on stderr.
    Jsonl,
    None,
}

/// A study run's progress on stderr: a bar, or one JSON line per batch written (`done`, `total`
/// instances, instance-steps, instance-steps/s, elapsed and ETA in seconds), or nothing.
pub struct Reporter {
    bar: Option<ProgressBar>,
    jsonl: bool,
    started: std::time::Instant,
    /// Instance-steps already done when this process started (a resumed run): not in its rate.
    baseline: std::cell::Cell<Option<u64>>,
}

impl Reporter {
    pub fn new(mode: ProgressMode, label: &str, total_steps: u64) -> Self {
        use std::io::IsTerminal;
        let mode = match mode {
            ProgressMode::Auto if std::io::stderr().is_terminal() => ProgressMode::Bar,
            ProgressMode::Auto => ProgressMode::Jsonl,
            m => m,
        };
        Self {
            bar: (mode == ProgressMode::Bar).then(|| steps_bar(label, total_steps)),
            jsonl: mode == ProgressMode::Jsonl,
            started: std::time::Instant::now(),
            baseline: std::cell::Cell::new(None),
        }
    }

    pub fn update(&self, p: &crate::study::run::RunProgress) {
        let base = *self.baseline.get().get_or_insert(if p.batch_written { 0 } else { p.steps_done });
        self.baseline.set(Some(base));
        if let Some(b) = &self.bar {
            b.set_position(p.steps_done);
        }
        if self.jsonl && p.batch_written {
            let elapsed = self.started.elapsed().as_secs_f64();
            let rate = p.steps_done.saturating_sub(base) as f64 / elapsed.max(1e-9);
            let eta = if p.steps_done > 0 { (p.steps_total - p.steps_done) as f64 / rate } else { f64::NAN };
            let line = serde_json::json!({
                "event": "batch",
                "done": p.instances_done,
                "total": p.instances_total,
                "steps_done": p.steps_done,
                "steps_total": p.steps_total,
                "steps_per_s": rate,
                "elapsed_s": elapsed,
                "eta_s": if eta.is_finite() { serde_json::json!(eta) } else { serde_json::Value::Null },
            });
            eprintln!("{line}");
        }
    }

    pub fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}

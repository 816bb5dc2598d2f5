//! Progress on stderr: a bar on a terminal; piped (a Slurm log), a line at least every 10 s; JSON
//! Lines on request; or nothing. Rates and ETAs come from the mean rate since the first progress
//! (start-up, e.g. a GPU's shader compilation, is not counted as throughput).

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressState, ProgressStyle};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// A count with an SI prefix, three significant digits: 950, 12.3 k, 3.76 M, 1.05 G.
pub fn si(x: f64) -> String {
    let (v, p) = match x.abs() {
        a if a >= 1e9 => (x / 1e9, " G"),
        a if a >= 1e6 => (x / 1e6, " M"),
        a if a >= 1e4 => (x / 1e3, " k"),
        _ => (x, " "),
    };
    let d = if v.abs() >= 100.0 {
        0
    } else if v.abs() >= 10.0 {
        1
    } else {
        2
    };
    let d = if p == " " { 0 } else { d };
    format!("{v:.d$}{p}").trim_end().to_string()
}

/// Seconds as people read an ETA ([`crate::study::estimate::duration_words`]), "…" while unknown.
pub fn eta_words(s: f64) -> String {
    if s.is_finite() { crate::study::estimate::duration_words(s.max(0.0)) } else { "…".into() }
}

/// The mean rate since the first progress: (elapsed since then, units done since then).
#[derive(Default)]
struct Since {
    first: Option<(Instant, u64)>,
}

impl Since {
    /// (rate per second, ETA in seconds) at `pos` of `len`; NaN until a quarter second of progress.
    fn at(&mut self, pos: u64, len: u64) -> (f64, f64) {
        let now = Instant::now();
        let &mut (t0, p0) = self.first.get_or_insert((now, pos));
        let dt = now.duration_since(t0).as_secs_f64();
        if dt < 0.25 || pos <= p0 {
            return (f64::NAN, f64::NAN);
        }
        let rate = (pos - p0) as f64 / dt;
        (rate, len.saturating_sub(pos) as f64 / rate)
    }
}

/// A bar counting instance-steps, with its rate ("3.76 M/s") and an ETA from the mean rate since
/// the first step (hidden when stderr is not a terminal).
pub fn steps_bar(label: &str, total: u64) -> ProgressBar {
    let bar = ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::stderr());
    let since = Arc::new(Mutex::new(Since::default()));
    let s2 = since.clone();
    bar.set_style(
        ProgressStyle::with_template(
            "{prefix} [{bar:30}] {percent:>3}% {human_pos}/{human_len} instance-steps, {rate}, eta {myeta}",
        )
        .expect("valid template")
        .with_key("rate", move |st: &ProgressState, w: &mut dyn std::fmt::Write| {
            let (r, _) = since.lock().expect("progress state").at(st.pos(), st.len().unwrap_or(0));
            let _ = write!(w, "{}", if r.is_finite() { format!("{}/s", si(r)) } else { "…/s".into() });
        })
        .with_key("myeta", move |st: &ProgressState, w: &mut dyn std::fmt::Write| {
            let (_, e) = s2.lock().expect("progress state").at(st.pos(), st.len().unwrap_or(0));
            let _ = write!(w, "{}", eta_words(e));
        })
        .progress_chars("=> "),
    );
    bar.set_prefix(label.to_string());
    bar
}

/// How `mrasweep run` reports progress.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum ProgressMode {
    /// The bar on a terminal, else a line at least every 10 s (a batch log, e.g. Slurm's).
    Auto,
    Bar,
    /// A line of text at least every 10 s (MRASWEEP_PROGRESS_EVERY_S sets the period) and at the end.
    Lines,
    /// One JSON object per finished batch on stderr (`"event": "batch"`), and one at least every 10 s
    /// (`"event": "progress"`).
    Jsonl,
    None,
}

/// What a run has done, shared between the run, the ticker thread and an interrupt's message.
#[derive(Default)]
pub struct Counts {
    pub steps_done: AtomicU64,
    pub steps_total: AtomicU64,
    /// Instances whose rows are durable (the manifest counts them).
    pub written: AtomicU64,
    pub instances_total: AtomicU64,
    /// Instance-steps a resumed folder held when this process started (not in its rate).
    pub baseline: AtomicU64,
}

impl Counts {
    fn store(&self, p: &crate::study::run::RunProgress) {
        self.steps_done.store(p.steps_done, Ordering::Relaxed);
        self.steps_total.store(p.steps_total, Ordering::Relaxed);
        self.written.store(p.instances_done, Ordering::Relaxed);
        self.instances_total.store(p.instances_total, Ordering::Relaxed);
    }

    /// (instance-steps done, of, instances written, of).
    pub fn get(&self) -> (u64, u64, u64, u64) {
        let l = |a: &AtomicU64| a.load(Ordering::Relaxed);
        (l(&self.steps_done), l(&self.steps_total), l(&self.written), l(&self.instances_total))
    }
}

/// A study run's progress on stderr: a bar, lines of text on a timer, JSON lines, or nothing.
pub struct Reporter {
    bar: Option<ProgressBar>,
    mode: ProgressMode,
    label: String,
    started: Instant,
    pub counts: Arc<Counts>,
    since: Arc<Mutex<Since>>,
    /// The ticker thread of `lines` and `jsonl` (dropping the sender stops it).
    ticker: Option<(std::sync::mpsc::Sender<()>, std::thread::JoinHandle<()>)>,
}

/// The period of piped progress lines: MRASWEEP_PROGRESS_EVERY_S, else 10 s.
pub fn line_period() -> Duration {
    let s = std::env::var("MRASWEEP_PROGRESS_EVERY_S").ok().and_then(|v| v.parse::<f64>().ok());
    Duration::from_secs_f64(s.filter(|s| s.is_finite() && *s > 0.0).unwrap_or(10.0))
}

impl Reporter {
    pub fn new(mode: ProgressMode, label: &str, total_steps: u64) -> Self {
        use std::io::IsTerminal;
        let mode = match mode {
            ProgressMode::Auto if std::io::stderr().is_terminal() => ProgressMode::Bar,
            ProgressMode::Auto => ProgressMode::Lines,
            m => m,
        };
        let counts = Arc::new(Counts::default());
        counts.steps_total.store(total_steps, Ordering::Relaxed);
        let since = Arc::new(Mutex::new(Since::default()));
        let mut r = Self {
            bar: (mode == ProgressMode::Bar).then(|| steps_bar(label, total_steps)),
            mode,
            label: label.to_string(),
            started: Instant::now(),
            counts,
            since,
            ticker: None,
        };
        if matches!(mode, ProgressMode::Lines | ProgressMode::Jsonl) {
            let (tx, rx) = std::sync::mpsc::channel::<()>();
            let line = r.line_maker();
            let period = line_period();
            let h = std::thread::spawn(move || {
                while let Err(std::sync::mpsc::RecvTimeoutError::Timeout) = rx.recv_timeout(period) {
                    eprintln!("{}", line("progress"));
                }
            });
            r.ticker = Some((tx, h));
        }
        r
    }

    /// The function that writes one progress line (text or JSON) from the shared counts.
    fn line_maker(&self) -> impl Fn(&str) -> String + Send + 'static {
        let (counts, since, started, label, json) = (
            self.counts.clone(),
            self.since.clone(),
            self.started,
            self.label.clone(),
            self.mode == ProgressMode::Jsonl,
        );
        move |event: &str| {
            let (sd, st, w, it) = counts.get();
            let (rate, eta) = since.lock().expect("progress state").at(sd, st);
            let elapsed = started.elapsed().as_secs_f64();
            // before a quarter second of progress: the mean rate since this process started
            let (rate, eta) = if rate.is_finite() || sd == 0 {
                (rate, eta)
            } else {
                let r = sd.saturating_sub(counts.baseline.load(Ordering::Relaxed)) as f64 / elapsed.max(1e-9);
                (r, if r > 0.0 { st.saturating_sub(sd) as f64 / r } else { f64::NAN })
            };
            // instances simulated, from the instance-steps (exact on the CPU, which counts an
            // instance when it finishes)
            let simulated = if st == 0 { 0 } else { ((sd as u128 * it as u128) / st as u128) as u64 };
            if json {
                return serde_json::json!({
                    "event": event,
                    "done": w,
                    "total": it,
                    "simulated": simulated,
                    "steps_done": sd,
                    "steps_total": st,
                    "steps_per_s": if rate.is_finite() { serde_json::json!(rate) } else { serde_json::Value::Null },
                    "elapsed_s": elapsed,
                    "eta_s": if eta.is_finite() { serde_json::json!(eta) } else { serde_json::Value::Null },
                })
                .to_string();
            }
            let pct = if st == 0 { 100.0 } else { 100.0 * sd as f64 / st as f64 };
            format!(
                "{label}: {pct:.0} %, {simulated} of {it} instances simulated ({w} written), {} instance-steps/s, elapsed {}, eta {}",
                if rate.is_finite() { si(rate) } else { "…".into() },
                eta_words(elapsed),
                eta_words(eta)
            )
        }
    }

    pub fn update(&self, p: &crate::study::run::RunProgress) {
        // the first report of a resumed run counts the batches its folder held: not this process's work
        if self.counts.steps_done.load(Ordering::Relaxed) == 0 && p.instances_done > 0 && p.instances_total > 0 {
            let held = (p.steps_total as u128 * p.instances_done as u128 / p.instances_total as u128) as u64;
            self.counts.baseline.store(held, Ordering::Relaxed);
        }
        self.counts.store(p);
        let _ = self.since.lock().expect("progress state").at(p.steps_done, p.steps_total);
        if let Some(b) = &self.bar {
            b.set_length(p.steps_total.max(1));
            b.set_position(p.steps_done);
        }
        if self.mode == ProgressMode::Jsonl && p.batch_written {
            eprintln!("{}", (self.line_maker())("batch"));
        }
    }

    /// Ends the display: the bar at 100 % and cleared, the ticker stopped; piped, a last line.
    pub fn finish(&mut self) {
        let (_, st, _, it) = self.counts.get();
        self.counts.steps_done.store(st, Ordering::Relaxed);
        self.counts.written.store(it, Ordering::Relaxed);
        if let Some(b) = &self.bar {
            b.set_position(b.length().unwrap_or(0));
            b.finish_and_clear();
        }
        if let Some((tx, h)) = self.ticker.take() {
            drop(tx);
            let _ = h.join();
            if self.mode == ProgressMode::Lines {
                eprintln!(
                    "{}: done, {it} instances in {}",
                    self.label,
                    eta_words(self.started.elapsed().as_secs_f64())
                );
            }
        }
    }
}

impl Drop for Reporter {
    fn drop(&mut self) {
        if let Some((tx, h)) = self.ticker.take() {
            drop(tx);
            let _ = h.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rates_and_etas_read_as_people_write_them() {
        let got: Vec<String> = [950.0, 12_345.0, 3_763_801.578_6, 1.05e9].iter().map(|x| si(*x)).collect();
        assert_eq!(got, ["950", "12.3 k", "3.76 M", "1.05 G"]);
        assert_eq!(eta_words(42.4), "42 s");
        assert_eq!(eta_words(185.0), "3.1 min");
        assert_eq!(eta_words(7800.0), "2.2 h");
        assert_eq!(eta_words(f64::NAN), "…");
    }
}

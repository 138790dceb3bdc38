//! Progress bars on stderr, drawn only on a terminal: the one piece of
//! presentation the commands share.

use anyhow::Result;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::Instant;
use stopgo_core::study::{self, SimRun};
use stopgo_core::Scenario;
use stopgo_report::ReportInput;

/// A progress bar of `total` steps drawn with `template`.
fn bar(total: u64, template: &str) -> indicatif::ProgressBar {
    let b = indicatif::ProgressBar::new(total);
    b.set_style(
        indicatif::ProgressStyle::with_template(template)
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    b
}

/// A progress bar on a terminal, shown only for work that takes over a second.
pub struct Progress {
    start: Instant,
    terminal: bool,
    bar: Option<indicatif::ProgressBar>,
    template: &'static str,
}

impl Progress {
    /// A bar drawn with `template` once the work has taken a second.
    pub fn new(template: &'static str) -> Self {
        Progress {
            start: Instant::now(),
            terminal: std::io::stderr().is_terminal(),
            bar: None,
            template,
        }
    }

    /// Reports `done` of `total`, with a message.
    pub fn set(&mut self, done: u64, total: u64, msg: &str) {
        if self.terminal && self.bar.is_none() && self.start.elapsed().as_secs_f64() > 1.0 {
            self.bar = Some(bar(total, self.template));
        }
        if let Some(b) = &self.bar {
            b.set_length(total);
            b.set_position(done);
            b.set_message(msg.to_string());
        }
    }

    /// Clears the bar.
    pub fn finish(self) {
        if let Some(b) = self.bar {
            b.finish_and_clear();
        }
    }
}

/// A bar counting the seeds of a study, on a terminal only.
pub fn seeds_bar(seeds: u64) -> Option<indicatif::ProgressBar> {
    std::io::stderr()
        .is_terminal()
        .then(|| bar(seeds, "{bar:40} {pos}/{len} seeds, eta {eta}"))
}

/// Simulates a scenario with a progress bar.
pub fn simulate(sc: &Scenario) -> Result<SimRun> {
    let mut p = Progress::new("{bar:40} {percent:>3}% simulated, eta {eta}");
    let run = study::simulate(sc, &mut |f: f64| p.set((f * 1000.0) as u64, 1000, ""))?;
    p.finish();
    Ok(run)
}

/// Simulates a scenario with the online metrics and `extra` observers, with a progress bar.
pub fn simulate_online(
    sc: &Scenario,
    opts: &stopgo_core::analysis::metrics::AnalyzeOptions,
    extra: &mut [&mut dyn stopgo_core::Observer],
    engine: study::EngineSettings,
) -> Result<study::OnlineRun> {
    let mut p = Progress::new("{bar:40} {percent:>3}% simulated, eta {eta}");
    let run = study::simulate_online_with(sc, opts, extra, engine, &mut |f: f64| {
        p.set((f * 1000.0) as u64, 1000, "")
    })?;
    p.finish();
    Ok(run)
}

/// Writes a report folder with a progress bar; returns the files written.
pub fn write_report(dir: &Path, input: &ReportInput) -> Result<Vec<PathBuf>> {
    let mut p = Progress::new("{bar:40} {pos}/{len} writing {msg}");
    let files = stopgo_report::write_report_folder(dir, input, &mut |name, k, n| {
        p.set(k as u64, n as u64, name)
    })?;
    p.finish();
    Ok(files)
}

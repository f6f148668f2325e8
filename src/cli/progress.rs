//! indicatif progress bars on a terminal; nothing in pipes, CI or with `--quiet`. The
//! engine announces one bar for the per-shape chain ("shapes", or "spectra" then
//! "descriptors" with `dataset.scale = "auto"`) and one per dataset stage; per-artifact
//! events of stages without a bar are ignored.
use crate::engine::log::Observer;
use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressState, ProgressStyle};
use std::collections::BTreeMap;
use std::io::IsTerminal;
use std::sync::Mutex;

/// Draws the announced bars on stderr when it is a terminal; prints notes unless quiet.
pub struct Bars {
    multi: Option<MultiProgress>,
    bars: Mutex<BTreeMap<&'static str, ProgressBar>>,
    quiet: bool,
}

impl Bars {
    pub fn new(quiet: bool) -> Bars {
        let multi = (!quiet && std::io::stderr().is_terminal())
            .then(|| MultiProgress::with_draw_target(ProgressDrawTarget::stderr()));
        Bars {
            multi,
            bars: Mutex::new(BTreeMap::new()),
            quiet,
        }
    }
}

impl Observer for Bars {
    fn stage_started(&self, stage: &'static str, total: u64) {
        let Some(multi) = &self.multi else { return };
        let style = ProgressStyle::with_template(
            "{prefix:>11} [{bar:30}] {human_pos}/{human_len} {rate:>8} eta {eta:>4} elapsed {elapsed}",
        )
        .map(|s| {
            s.with_key("rate", |state: &ProgressState, w: &mut dyn std::fmt::Write| {
                let _ = write!(w, "{:.1}/s", state.per_sec());
            })
        })
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> ");
        let bar = multi.add(ProgressBar::new(total).with_style(style).with_prefix(stage));
        if let Ok(mut bars) = self.bars.lock() {
            if let Some(old) = bars.insert(stage, bar) {
                old.finish_and_clear();
            }
        }
    }

    fn stage_progress(&self, stage: &'static str) {
        if let Ok(bars) = self.bars.lock() {
            if let Some(b) = bars.get(stage) {
                b.inc(1);
            }
        }
    }

    fn stage_finished(&self, stage: &'static str) {
        if let Ok(bars) = self.bars.lock() {
            if let Some(b) = bars.get(stage) {
                b.set_position(b.length().unwrap_or(0));
                b.finish();
            }
        }
    }

    fn note(&self, line: &str) {
        if self.quiet {
            return;
        }
        match &self.multi {
            Some(m) => {
                let _ = m.println(line);
            }
            None => eprintln!("{line}"),
        }
    }
}

impl Drop for Bars {
    fn drop(&mut self) {
        if let Some(m) = &self.multi {
            let _ = m.clear();
        }
    }
}

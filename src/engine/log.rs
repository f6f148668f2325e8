//! What a build did: which artifacts it computed (per stage), how long they took, and the
//! notes (repairs, recomputed corrupt artifacts) that the build log shows. Progress is pushed
//! to an [`Observer`] so that the engine never prints.
use super::key::Key;
use std::collections::{BTreeMap, BTreeSet};
use std::sync::Mutex;
use std::time::Duration;

/// Receives progress events; the CLI draws indicatif bars from them.
pub trait Observer: Send + Sync {
    /// `total` artifacts of `stage` will be needed (announced before the work starts).
    fn stage_started(&self, _stage: &'static str, _total: u64) {}
    /// One artifact of `stage` is available (computed or found).
    fn stage_progress(&self, _stage: &'static str) {}
    fn stage_finished(&self, _stage: &'static str) {}
    /// A line for the build log (repairs, warnings).
    fn note(&self, _line: &str) {}
}

/// An observer that ignores everything.
pub struct Silent;
impl Observer for Silent {}

#[derive(Default, Debug, Clone)]
pub struct StageLog {
    pub computed: BTreeSet<Key>,
    pub seconds: f64,
}

/// Shared, thread-safe record of one build.
#[derive(Default)]
pub struct BuildLog {
    stages: Mutex<BTreeMap<&'static str, StageLog>>,
    notes: Mutex<Vec<String>>,
}

impl BuildLog {
    pub fn reset(&self) {
        if let Ok(mut s) = self.stages.lock() {
            s.clear();
        }
        if let Ok(mut n) = self.notes.lock() {
            n.clear();
        }
    }

    pub fn computed(&self, stage: &'static str, key: Key, took: Duration) {
        if let Ok(mut s) = self.stages.lock() {
            let e = s.entry(stage).or_default();
            e.computed.insert(key);
            e.seconds += took.as_secs_f64();
        }
    }

    /// Takes one shape's artifacts, `(stage, key)` in a fixed order, out of the computed
    /// sets; bit i of the result says whether the i-th was computed. The per-shape chain
    /// reports its artifacts so, and the log does not grow with the dataset.
    pub fn take_computed(&self, artifacts: impl Iterator<Item = (&'static str, Key)>) -> u16 {
        let Ok(mut s) = self.stages.lock() else {
            return 0;
        };
        let mut bits = 0;
        for (i, (stage, key)) in artifacts.enumerate() {
            if s.get_mut(stage).is_some_and(|l| l.computed.remove(&key)) {
                bits |= 1 << i;
            }
        }
        bits
    }

    pub fn note(&self, line: String) {
        if let Ok(mut n) = self.notes.lock() {
            n.push(line);
        }
    }

    pub fn stages(&self) -> BTreeMap<&'static str, StageLog> {
        self.stages.lock().map(|s| s.clone()).unwrap_or_default()
    }

    /// Notes in a deterministic order (they are produced by parallel workers).
    pub fn notes(&self) -> Vec<String> {
        let mut n = self.notes.lock().map(|n| n.clone()).unwrap_or_default();
        n.sort();
        n.dedup();
        n
    }
}

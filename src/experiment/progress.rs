//! What a training run's progress line reports: the curriculum phase of the newest
//! episode and the captures of the learners' own episodes (demonstrations, where the
//! scripted police act, are counted apart), with a Wilson interval.

#![forbid(unsafe_code)]

use std::collections::VecDeque;

use crate::proficiency::wilson;
use crate::rl::EpisodeRecord;
use crate::sim::Status;

/// The learners' recent captures, fed one finished episode at a time.
#[derive(Debug, Clone)]
pub struct TrainingProgress {
    window: usize,
    recent: VecDeque<bool>,
    demonstrations: u64,
    episodes: u64,
    phase: &'static str,
}

/// A snapshot of [`TrainingProgress`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProgressSummary {
    /// Curriculum phase of the newest episode (`demo`, `scripted`, `main`).
    pub phase: &'static str,
    /// Episodes seen, and of them scripted demonstrations.
    pub episodes: u64,
    /// Demonstrations among them.
    pub demonstrations: u64,
    /// The learners' episodes in the window (at most its size).
    pub window: usize,
    /// Their captures.
    pub captures: usize,
    /// Capture rate and its 95 % Wilson interval, when the window holds an episode.
    pub rate: Option<(f64, f64, f64)>,
}

impl TrainingProgress {
    /// Over the learners' last `window` episodes.
    pub fn new(window: usize) -> Self {
        Self {
            window: window.max(1),
            recent: VecDeque::new(),
            demonstrations: 0,
            episodes: 0,
            phase: "main",
        }
    }

    /// Count a finished episode.
    pub fn record(&mut self, rec: &EpisodeRecord) {
        self.episodes += 1;
        self.phase = rec.phase;
        if rec.phase == "demo" {
            self.demonstrations += 1;
            return;
        }
        self.recent.push_back(rec.status == Status::Captured);
        if self.recent.len() > self.window {
            self.recent.pop_front();
        }
    }

    /// Where the run stands.
    pub fn summary(&self) -> ProgressSummary {
        let n = self.recent.len();
        let k = self.recent.iter().filter(|&&c| c).count();
        let rate = (n > 0).then(|| {
            let (lo, hi) = wilson(k as u64, n as u64);
            (k as f64 / n as f64, lo, hi)
        });
        ProgressSummary {
            phase: self.phase,
            episodes: self.episodes,
            demonstrations: self.demonstrations,
            window: n,
            captures: k,
            rate,
        }
    }
}

impl ProgressSummary {
    /// The progress line's text: the phase, then the learners' capture rate with its
    /// interval, or that they have not acted yet.
    pub fn text(&self) -> String {
        let phase = match self.phase {
            "demo" => "demonstrations (scripted police act)",
            "scripted" => "vs the scripted criminal",
            _ => "main phase",
        };
        match self.rate {
            Some((r, lo, hi)) => format!(
                "{phase}; learners' captures (last {}) {:.0}% [{:.0}-{:.0}%]",
                self.window,
                100.0 * r,
                100.0 * lo,
                100.0 * hi
            ),
            None => format!("{phase}; the learners have not acted yet"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rec(index: u64, phase: &'static str, captured: bool) -> EpisodeRecord {
        EpisodeRecord {
            index,
            seed: 0,
            steps: 1,
            sim_steps: 1,
            status: if captured {
                Status::Captured
            } else {
                Status::SiteReached
            },
            capture_time_s: None,
            police_reward: 0.0,
            criminal_reward: 0.0,
            engaged: Vec::new(),
            phase,
        }
    }

    #[test]
    fn demonstrations_are_not_the_learners_captures() {
        let mut p = TrainingProgress::new(100);
        for k in 0..40 {
            p.record(&rec(k, "demo", k % 3 != 0));
        }
        let s = p.summary();
        assert_eq!(
            (s.phase, s.demonstrations, s.window, s.rate),
            ("demo", 40, 0, None)
        );
        assert!(s.text().contains("have not acted yet"), "{}", s.text());
        for k in 40..44 {
            p.record(&rec(k, "scripted", k == 40));
        }
        let s = p.summary();
        assert_eq!((s.window, s.captures), (4, 1));
        let (r, lo, hi) = s.rate.unwrap();
        assert!((r - 0.25).abs() < 1e-12 && lo >= 0.0 && hi <= 1.0 && lo < r && r < hi);
        assert!(s
            .text()
            .starts_with("vs the scripted criminal; learners' captures (last 4) 25% ["));
    }

    #[test]
    fn the_window_keeps_the_newest_episodes() {
        let mut p = TrainingProgress::new(3);
        for (k, c) in [true, true, false, false, false].into_iter().enumerate() {
            p.record(&rec(k as u64, "main", c));
        }
        let s = p.summary();
        assert_eq!((s.window, s.captures, s.episodes), (3, 0, 5));
        assert_eq!(s.rate.unwrap().1, 0.0);
    }
}

//! Memory before allocation: what a job will hold, estimated from its sizes, against what
//! this process may use (the address-space limit `ulimit -v`, the cgroup's `memory.max`,
//! the machine's RAM), refused with the estimate before the first large allocation — so
//! that a request too big for the machine is an exit 2 naming its parts, not an abort.

#![forbid(unsafe_code)]

use crate::error::{Error, Result};

/// What a job will hold at its peak, by part.
#[derive(Debug, Clone, PartialEq)]
pub struct Estimate {
    what: String,
    parts: Vec<(&'static str, u64)>,
}

/// The most this process may use, and the limit it comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Budget {
    /// Bytes still available under the limit.
    pub bytes: u64,
    /// Which limit (`ulimit -v`, the cgroup's memory.max or the machine's RAM).
    pub source: &'static str,
}

/// Reserved on top of every estimate: the binary, thread stacks and allocator arenas (a
/// glibc arena reserves 64 MiB of address space per thread).
const OVERHEAD: u64 = 256 << 20;

impl Estimate {
    /// An estimate for `what` (named in the refusal: "simulating map 'x'").
    pub fn new(what: impl Into<String>) -> Self {
        Self {
            what: what.into(),
            parts: Vec::new(),
        }
    }

    /// Add `count` items of `size` bytes as the part `name`.
    pub fn part(mut self, name: &'static str, count: u64, size: u64) -> Self {
        self.parts.push((name, count.saturating_mul(size)));
        self
    }

    /// Bytes in all.
    pub fn total(&self) -> u64 {
        self.parts.iter().fold(0u64, |a, p| a.saturating_add(p.1))
    }

    /// Refuse the job when it would not fit this process's budget ([`Budget::here`]).
    ///
    /// # Errors
    /// [`Error::Request`] with the estimate, its largest parts and the limit.
    pub fn check(&self) -> Result<()> {
        self.check_against(Budget::here())
    }

    /// [`Estimate::check`] against `budget` (`None`: no limit known, always fits).
    ///
    /// # Errors
    /// As [`Estimate::check`].
    pub fn check_against(&self, budget: Option<Budget>) -> Result<()> {
        let Some(b) = budget else { return Ok(()) };
        let need = self.total().saturating_add(OVERHEAD);
        if need <= b.bytes {
            return Ok(());
        }
        let mut parts = self.parts.clone();
        parts.sort_by_key(|p| std::cmp::Reverse(p.1));
        let listed: Vec<String> = parts
            .iter()
            .take(3)
            .map(|(n, v)| format!("{n} {}", gib(*v)))
            .collect();
        Err(Error::request(format!(
            "{} needs about {} ({}), more than the {} this process may still use ({}); refused before allocating",
            self.what,
            gib(need),
            listed.join(", "),
            gib(b.bytes),
            b.source
        )))
    }
}

fn gib(bytes: u64) -> String {
    format!("{:.2} GiB", bytes as f64 / f64::from(1u32 << 30))
}

impl Budget {
    /// The tightest of the address-space limit (less the address space in use), the
    /// cgroup's memory.max (less its current use) and the machine's RAM; `None` where
    /// none can be read (not Linux).
    pub fn here() -> Option<Budget> {
        let read = |p: &str| std::fs::read_to_string(p).ok();
        let mut out: Option<Budget> = None;
        let mut consider = |bytes: Option<u64>, source: &'static str| {
            if let Some(bytes) = bytes {
                if out.is_none_or(|o| bytes < o.bytes) {
                    out = Some(Budget { bytes, source });
                }
            }
        };
        let used_vm = read("/proc/self/status").and_then(|s| kib_field(&s, "VmSize:"));
        let rlimit = read("/proc/self/limits").and_then(|s| address_limit(&s));
        consider(
            rlimit.map(|l| l.saturating_sub(used_vm.unwrap_or(0))),
            "the address-space limit, ulimit -v",
        );
        let cg_max = read("/sys/fs/cgroup/memory.max").and_then(|s| s.trim().parse::<u64>().ok());
        let cg_now =
            read("/sys/fs/cgroup/memory.current").and_then(|s| s.trim().parse::<u64>().ok());
        consider(
            cg_max.map(|m| m.saturating_sub(cg_now.unwrap_or(0))),
            "the cgroup's memory.max",
        );
        consider(
            read("/proc/meminfo").and_then(|s| kib_field(&s, "MemTotal:")),
            "the machine's RAM",
        );
        out
    }
}

/// A `Name:   123 kB` field of /proc, in bytes.
fn kib_field(text: &str, name: &str) -> Option<u64> {
    let line = text.lines().find(|l| l.starts_with(name))?;
    let kib: u64 = line[name.len()..].split_whitespace().next()?.parse().ok()?;
    Some(kib.saturating_mul(1024))
}

/// The soft "Max address space" of /proc/self/limits, in bytes (`None`: unlimited).
fn address_limit(text: &str) -> Option<u64> {
    let line = text.lines().find(|l| l.starts_with("Max address space"))?;
    line["Max address space".len()..]
        .split_whitespace()
        .next()?
        .parse()
        .ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_estimate_over_the_budget_is_refused_with_its_parts_and_the_limit() {
        let e = Estimate::new("simulating map 'big'")
            .part("terrain graphs", 5, 2 << 30)
            .part("fields", 1, 1 << 30);
        assert_eq!(e.total(), 11 << 30);
        let small = Budget {
            bytes: 6 << 30,
            source: "the address-space limit, ulimit -v",
        };
        let msg = e.check_against(Some(small)).unwrap_err().to_string();
        assert!(msg.contains("simulating map 'big' needs about 11.25 GiB (terrain graphs 10.00 GiB, fields 1.00 GiB), more than the 6.00 GiB"), "{msg}");
        assert!(msg.contains("ulimit -v"), "{msg}");
        let large = Budget {
            bytes: 12 << 30,
            ..small
        };
        assert!(e.check_against(Some(large)).is_ok());
        assert!(e.check_against(None).is_ok());
        // Sizes past u64 saturate instead of wrapping to a small number.
        let huge = Estimate::new("x").part("p", u64::MAX, 8);
        assert!(huge.check_against(Some(large)).is_err());
    }

    #[test]
    fn proc_fields_are_read_in_bytes() {
        assert_eq!(kib_field("VmSize:\t  2048 kB\n", "VmSize:"), Some(2 << 20));
        let limits = "Limit                     Soft Limit           Hard Limit           Units\nMax address space         6144000000           unlimited            bytes\n";
        assert_eq!(address_limit(limits), Some(6_144_000_000));
        let none = "Max address space         unlimited            unlimited            bytes\n";
        assert_eq!(address_limit(none), None);
    }
}

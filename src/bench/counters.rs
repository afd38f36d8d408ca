//! Hardware event counters for the benchmark's rows, where the kernel exposes them
//! (`perf_event_open`, through the `perf-event` crate): instructions, cache references, cache
//! misses and last-level-cache read misses, counted in user space on every worker thread of
//! the current rayon pool while a row traces. Virtual machines often expose no PMU; then
//! opening fails and the report says so ("not available on this machine (perf_event_open:
//! ...)") — cachegrind (`scripts/cachegrind.sh`) is the fallback.
//!
//! Each worker thread opens its own counter group once (counters follow the thread that
//! opened them) and keeps it in a thread-local; a measurement resets and enables every thread's
//! group, runs the work, disables them and adds the counts up. Multiplexed counts are scaled by
//! enabled / running time, as `perf stat` does.

use perf_event::events::{Cache, CacheOp, CacheResult, Event, Hardware, Software, WhichCache};
use perf_event::{Builder, Counter, Group};
use std::cell::RefCell;

/// One event the benchmark can count.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CounterEvent {
    /// Retired instructions.
    Instructions,
    /// Cache references (the kernel's generic event: last-level cache accesses on x86).
    CacheReferences,
    /// Cache misses (the generic event: last-level misses on x86).
    CacheMisses,
    /// Last-level cache read misses.
    LlcReadMisses,
    /// Task clock, nanoseconds (a software event: available where hardware ones are not;
    /// used to test the counting itself).
    TaskClock,
}

/// The events of a benchmark row.
pub const ROW_EVENTS: [CounterEvent; 4] = [
    CounterEvent::Instructions,
    CounterEvent::CacheReferences,
    CounterEvent::CacheMisses,
    CounterEvent::LlcReadMisses,
];

impl CounterEvent {
    fn event(self) -> Event {
        match self {
            CounterEvent::Instructions => Hardware::INSTRUCTIONS.into(),
            CounterEvent::CacheReferences => Hardware::CACHE_REFERENCES.into(),
            CounterEvent::CacheMisses => Hardware::CACHE_MISSES.into(),
            CounterEvent::LlcReadMisses => Cache {
                which: WhichCache::LL,
                operation: CacheOp::READ,
                result: CacheResult::MISS,
            }
            .into(),
            CounterEvent::TaskClock => Software::TASK_CLOCK.into(),
        }
    }

    /// `perf stat`'s name of the event.
    pub fn name(self) -> &'static str {
        match self {
            CounterEvent::Instructions => "instructions",
            CounterEvent::CacheReferences => "cache-references",
            CounterEvent::CacheMisses => "cache-misses",
            CounterEvent::LlcReadMisses => "LLC-load-misses",
            CounterEvent::TaskClock => "task-clock",
        }
    }
}

/// Why events could not be counted.
#[derive(Debug, thiserror::Error)]
pub enum CounterError {
    /// `perf_event_open` failed: for the group, or for one of its events.
    #[error(
        "perf_event_open{}: {source}",
        event.map(|e| format!(" ({})", e.name())).unwrap_or_default()
    )]
    Open {
        /// The event whose counter could not be opened (`None`: the group's leader).
        event: Option<CounterEvent>,
        /// The kernel's reason.
        source: std::io::Error,
    },
    /// A call on an open group failed.
    #[error("perf {call}: {source}")]
    Group {
        /// The call: `reset`, `enable`, `disable` or `read`.
        call: &'static str,
        /// The kernel's reason.
        source: std::io::Error,
    },
    /// The calling thread's counters are already in use (a measurement inside another).
    #[error("counters in use on this thread")]
    InUse,
}

/// One thread's open group.
struct ThreadCounters {
    events: Vec<CounterEvent>,
    group: Group,
    counters: Vec<Counter>,
}

impl ThreadCounters {
    fn open(events: &[CounterEvent]) -> Result<ThreadCounters, CounterError> {
        let mut group = Group::new().map_err(|source| CounterError::Open {
            event: None,
            source,
        })?;
        let mut counters = Vec::with_capacity(events.len());
        for &e in events {
            let c = Builder::new()
                .group(&mut group)
                .kind(e.event())
                .build()
                .map_err(|source| CounterError::Open {
                    event: Some(e),
                    source,
                })?;
            counters.push(c);
        }
        Ok(ThreadCounters {
            events: events.to_vec(),
            group,
            counters,
        })
    }
}

thread_local! {
    /// This thread's counters, opened on its first measurement.
    static MINE: RefCell<Option<ThreadCounters>> = const { RefCell::new(None) };
}

/// Runs `f` on the calling thread's counters for `events` (opened or reopened as needed).
fn with_mine<R>(
    events: &[CounterEvent],
    f: impl FnOnce(&mut ThreadCounters) -> Result<R, CounterError>,
) -> Result<R, CounterError> {
    MINE.with(|slot| {
        let mut slot = slot.try_borrow_mut().map_err(|_| CounterError::InUse)?;
        let mine = match slot.take() {
            Some(c) if c.events == events => slot.insert(c),
            _ => slot.insert(ThreadCounters::open(events)?),
        };
        f(mine)
    })
}

/// The error of group call `call`.
fn group_call(call: &'static str) -> impl Fn(std::io::Error) -> CounterError {
    move |source| CounterError::Group { call, source }
}

/// Counts `events` on every thread of the current rayon pool while `work` runs; returns its
/// result and the totals (in `events` order), or why they could not be counted. Call it from
/// inside the pool (`pool.install`) whose threads do the work.
pub fn measure<R>(
    events: &[CounterEvent],
    work: impl FnOnce() -> R,
) -> (R, Result<Vec<u64>, CounterError>) {
    let started: Vec<Result<(), CounterError>> = rayon::broadcast(|_| {
        with_mine(events, |c| {
            c.group.reset().map_err(group_call("reset"))?;
            c.group.enable().map_err(group_call("enable"))
        })
    });
    let out = work();
    let read: Vec<Result<Vec<u64>, CounterError>> = rayon::broadcast(|_| {
        with_mine(events, |c| {
            c.group.disable().map_err(group_call("disable"))?;
            let counts = c.group.read().map_err(group_call("read"))?;
            let (en, run) = (counts.time_enabled(), counts.time_running());
            let scale = if run > 0 { en as f64 / run as f64 } else { 0.0 };
            Ok(c.counters
                .iter()
                .map(|k| (counts.get(k).copied().unwrap_or(0) as f64 * scale) as u64)
                .collect())
        })
    });
    let totals = started
        .into_iter()
        .collect::<Result<Vec<()>, CounterError>>()
        .and_then(|_| {
            let per: Vec<Vec<u64>> = read.into_iter().collect::<Result<_, _>>()?;
            Ok((0..events.len())
                .map(|i| per.iter().map(|v| v.get(i).copied().unwrap_or(0)).sum())
                .collect())
        });
    (out, totals)
}

/// Whether `events` can be counted here: `Ok` or the reason ("perf_event_open: ...").
pub fn probe(events: &[CounterEvent]) -> Result<(), CounterError> {
    ThreadCounters::open(events).map(|_| ())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The counting itself, on the software task clock (which VMs without a PMU still have):
    /// the same work on both worker threads counts about twice the work on one, and sleeping
    /// counts next to nothing. (Fixed work, not fixed time: on a loaded machine a thread gets
    /// only part of the wall time.)
    #[test]
    fn task_clock_counts_the_work_of_every_worker_thread() {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .unwrap();
        let work = || {
            let mut x = 0u64;
            for i in 0..40_000_000u64 {
                x = std::hint::black_box(x.wrapping_mul(31).wrapping_add(i));
            }
            x
        };
        let ev = [CounterEvent::TaskClock];
        let (_, both) = pool.install(|| measure(&ev, || rayon::broadcast(|_| work())));
        let (_, one) = pool.install(|| {
            measure(&ev, || {
                rayon::broadcast(|c| if c.index() == 0 { work() } else { 0 })
            })
        });
        let (_, idle) = pool.install(|| {
            measure(&ev, || {
                std::thread::sleep(std::time::Duration::from_millis(50))
            })
        });
        let (both, one, idle) = (
            both.expect("the software task clock opens")[0],
            one.unwrap()[0],
            idle.unwrap()[0],
        );
        assert!(one > 5_000_000, "one thread's work: {one} ns");
        assert!(both as f64 > 1.4 * one as f64, "both {both} vs one {one}");
        assert!(idle < one / 4, "idle {idle} vs one {one}");
    }

    /// The hardware events either count something or say why not (on this project's VMs:
    /// not supported), never panic.
    #[test]
    fn hardware_events_count_or_explain() {
        match probe(&ROW_EVENTS) {
            Ok(()) => {
                let (_, c) = measure(&ROW_EVENTS, || {
                    let v: Vec<u64> = (0..1_000_000).collect();
                    std::hint::black_box(v.iter().sum::<u64>())
                });
                assert!(c.unwrap()[0] > 1_000_000);
            }
            Err(e) => {
                assert!(matches!(e, CounterError::Open { .. }), "{e:?}");
                assert!(e.to_string().starts_with("perf_event_open"), "{e}");
            }
        }
    }
}

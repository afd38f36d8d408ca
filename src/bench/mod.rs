//! The benchmark suite: what ray order buys, on both tracing paths.
//!
//! [`Workload::build`] makes the secondary rays a render would trace (two diffuse bounces and
//! their next-event shadow rays, from the camera's primary hits) and stores them once;
//! [`run`](mod@run) orders them (generation / random / clustered, the renderer's own ordering code) and
//! traces the very same rays with every engine ([`Engine`]: Embree `rtcIntersect1` loop,
//! incoherent and coherent streams; BVH single-ray and cluster traversal), repetitions
//! interleaved (A B C A B C ...), and reports medians with min/max in a [`BenchReport`]
//! (terminal table or JSON). Sweeps over epsilon and the origin-cell size, thread scaling and
//! PNG charts (drawn by the command line) sit on top. Timed runs never count: the BVH's counters come from a
//! separate, untimed run over the same ordered rays.

pub mod counters;
pub mod engines;
pub mod orderings;
pub mod render;
pub mod report;
pub mod run;
pub mod workload;

pub use engines::{BackendKind, Engine, Engines};
pub use orderings::{order_stream_with, BenchOrder};
pub use report::{
    BenchReport, ClusterShape, ComboResult, RankResults, StreamInfo, SweepPoint, SweepResult,
};
pub use run::{
    all_combos, combos_for, order_stream, order_stream_into, run, trace_all, trace_timed,
    BenchConfig, Combo, OrderedStream, SweepParam, TraceTimes,
};
pub use workload::{RayKind, Stream, Workload, WorkloadParams};

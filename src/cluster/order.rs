//! The orders a stream can be traced in, and the work units (clusters) an order produces.

use std::str::FromStr;

/// The order in which a stored stream is traced (`--order`).
///
/// ```
/// use clustray::cluster::Order;
/// let o: Order = "clustered".parse().unwrap();
/// assert_eq!(o, Order::Clustered);
/// assert_eq!(o.as_str(), "clustered");
/// assert_eq!("sideways".parse::<Order>().unwrap_err().name, "sideways");
/// // Clustering pays only where the scene is large and so is the stream.
/// assert_eq!(Order::Auto.resolve(36, 1 << 20), Order::Generation);
/// assert_eq!(Order::Auto.resolve(4_000_000, 1 << 20), Order::Clustered);
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Order {
    /// As spawned: pixel order.
    Generation,
    /// A deterministic shuffle (the incoherent baseline).
    Random,
    /// The paper's clusters: (direction cell, origin cell).
    Clustered,
    /// Clustered where it pays, generation where it does not ([`Order::resolve`]). The
    /// ordering functions order `Auto` streams as generation; callers resolve it first.
    #[default]
    Auto,
}

/// `Auto` clusters scenes of at least this many triangles...
pub const AUTO_MIN_TRIANGLES: usize = 2_000_000;
/// ...whose streams hold at least this many rays.
pub const AUTO_MIN_RAYS: usize = 1 << 18;

/// An order name that is not one of the orders expected ([`Order`]'s or
/// [`crate::bench::BenchOrder`]'s).
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("unknown order '{name}' (expected {expected})")]
pub struct UnknownOrder {
    /// The name given.
    pub name: String,
    /// The names accepted, as a phrase ("auto, generation, random or clustered").
    pub expected: String,
}

impl FromStr for Order {
    type Err = UnknownOrder;
    fn from_str(s: &str) -> Result<Order, UnknownOrder> {
        match s {
            "generation" => Ok(Order::Generation),
            "random" => Ok(Order::Random),
            "clustered" => Ok(Order::Clustered),
            "auto" => Ok(Order::Auto),
            _ => Err(UnknownOrder {
                name: s.to_string(),
                expected: "auto, generation, random or clustered".to_string(),
            }),
        }
    }
}

impl Order {
    /// The command-line spelling.
    pub fn as_str(self) -> &'static str {
        match self {
            Order::Generation => "generation",
            Order::Random => "random",
            Order::Clustered => "clustered",
            Order::Auto => "auto",
        }
    }

    /// The concrete order for a scene of `triangles` triangles traced in streams of up to
    /// `rays` rays: `Auto` becomes clustered when both are large (the BVH no longer fits in
    /// the caches the clusters keep warm, and clusters are big enough to pay for their
    /// ordering), generation otherwise; the other orders stay as they are. The thresholds are
    /// measured: on this project's machines clustering loses on every scene under 1M triangles
    /// and gains 5-10% of the whole render from 3M (BENCHMARKS.md, "Whole renders").
    pub fn resolve(self, triangles: usize, rays: usize) -> Order {
        match self {
            Order::Auto if triangles >= AUTO_MIN_TRIANGLES && rays >= AUTO_MIN_RAYS => {
                Order::Clustered
            }
            Order::Auto => Order::Generation,
            o => o,
        }
    }

    /// All orders, in the order benchmarks report them.
    pub const ALL: [Order; 3] = [Order::Generation, Order::Random, Order::Clustered];
}

/// A contiguous range of the ordered stream traced as one unit.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Cluster {
    /// First slot.
    pub start: u32,
    /// Number of rays.
    pub len: u32,
}

/// Size statistics of one ordering.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct OrderStats {
    /// Rays ordered.
    pub rays: usize,
    /// Clusters (work units) produced.
    pub clusters: usize,
    /// Largest cluster.
    pub max_cluster: usize,
    /// Distinct keys before splitting/merging (clustered order only).
    pub distinct_keys: usize,
    /// Rays in the largest bucket of the first (top-digit) pass of the key sort, 0 where the
    /// order sorts no keys. Each bucket is sorted by one worker, so a bucket holding most of
    /// the rays means the sort ran on one thread: the keys' significant bits were
    /// misdeclared, or the rays really share their top digit.
    pub largest_bucket: usize,
    /// Non-empty buckets of that first pass (of 256), 0 where no keys are sorted.
    pub buckets_used: usize,
}

impl OrderStats {
    /// The statistics of `rays` rays cut into `clusters`, of which `distinct_keys` distinct keys.
    pub fn of(rays: usize, clusters: &[Cluster], distinct_keys: usize) -> OrderStats {
        OrderStats {
            rays,
            clusters: clusters.len(),
            max_cluster: clusters.iter().map(|c| c.len as usize).max().unwrap_or(0),
            distinct_keys,
            largest_bucket: 0,
            buckets_used: 0,
        }
    }

    /// Mean rays per cluster.
    pub fn mean_cluster(&self) -> f64 {
        if self.clusters == 0 {
            0.0
        } else {
            self.rays as f64 / self.clusters as f64
        }
    }
}

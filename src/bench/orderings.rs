//! The orderings the benchmark compares (`clustray bench --order`): the renderer's three and the
//! literature's others, each a key for the one ordering engine ([`StreamOrder`]), so every
//! ordering is sorted, cut into clusters and charged the same way on the same rays.
//!
//! | `--order` | key | clusters | after |
//! |---|---|---|---|
//! | `generation` | none (spawn order) | chunks of `max_cluster` | — |
//! | `random` | hash of the index | chunks of `max_cluster` | — |
//! | `clustered` | origin cell (Morton), direction cell | runs of equal keys | the paper |
//! | `octant-morton` | direction octant, origin cell (Morton) | runs | the classic coarse sort |
//! | `morton` | origin cell (Morton) | runs | origin-only sorting |
//! | `direction` | direction cell | runs | direction binning |
//! | `hilbert` | origin cell (Hilbert), direction cell | runs | the paper, Hilbert curve |
//! | `termination` | origin and estimated end point cells, interleaved | runs | Meister et al. 2020 |
//! | `ray-classes` | origin cell, octant, direction cell; BVH `entry` mode | runs | Hendrich et al. 2019 |
//! | `local-sort` | the paper's key, sorted within cache-sized windows only | runs per window | Áfra et al. 2016 |

use super::engines::Engines;
use super::run::OrderedStream;
use super::workload::{RayKind, Stream};
use crate::bvh::entry::EntryCut;
use crate::cluster::keys::{termination_point, KeyKind, Keys};
use crate::cluster::stream::whole_regions;
use crate::cluster::{ClusterParams, Order, StreamOrder, UnknownOrder};
use crate::ray::Ray;
use crate::scene::Aabb;
use rayon::prelude::*;
use std::str::FromStr;

/// One ordering of the benchmark.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum BenchOrder {
    /// Spawn (pixel) order.
    Generation,
    /// A deterministic shuffle (the incoherent baseline).
    Random,
    /// The paper's clusters.
    Clustered,
    /// Direction octant, then the origin's Morton code.
    OctantMorton,
    /// The origin's Morton code alone.
    Morton,
    /// The direction cell alone.
    Direction,
    /// The paper's key with a Hilbert curve over the origin cells.
    Hilbert,
    /// Origin and estimated termination point.
    Termination,
    /// Ray classes (origin cell, octant, direction cell); the BVH traces them from cached
    /// entry nodes in its `entry` mode.
    RayClasses,
    /// The paper's key sorted within cache-sized windows of the spawn order, no global sort.
    LocalSort,
}

impl BenchOrder {
    /// Every ordering, in report order.
    pub const ALL: [BenchOrder; 10] = [
        BenchOrder::Generation,
        BenchOrder::Random,
        BenchOrder::Clustered,
        BenchOrder::OctantMorton,
        BenchOrder::Morton,
        BenchOrder::Direction,
        BenchOrder::Hilbert,
        BenchOrder::Termination,
        BenchOrder::RayClasses,
        BenchOrder::LocalSort,
    ];

    /// The renderer's orders (the bench's default table).
    pub const RENDERER: [BenchOrder; 3] = [
        BenchOrder::Generation,
        BenchOrder::Random,
        BenchOrder::Clustered,
    ];

    /// The `--order` spelling (and the JSON `order` field).
    pub fn as_str(self) -> &'static str {
        match self {
            BenchOrder::Generation => "generation",
            BenchOrder::Random => "random",
            BenchOrder::Clustered => "clustered",
            BenchOrder::OctantMorton => "octant-morton",
            BenchOrder::Morton => "morton",
            BenchOrder::Direction => "direction",
            BenchOrder::Hilbert => "hilbert",
            BenchOrder::Termination => "termination",
            BenchOrder::RayClasses => "ray-classes",
            BenchOrder::LocalSort => "local-sort",
        }
    }

    /// What the ordering is and where it comes from (the help text and the README's table).
    pub fn reference(self) -> &'static str {
        match self {
            BenchOrder::Generation => "spawn (pixel) order, as a wavefront renderer keeps it",
            BenchOrder::Random => "a deterministic shuffle: the incoherent baseline",
            BenchOrder::Clustered => {
                "the paper's clusters: origin cell (Morton) then direction cell (../shared/METHOD.md)"
            }
            BenchOrder::OctantMorton => {
                "direction octant, then the origin cell's Morton code: the classic coarse ray sort"
            }
            BenchOrder::Morton => "the origin cell's Morton code alone",
            BenchOrder::Direction => "the direction cell (cube map, epsilon) alone",
            BenchOrder::Hilbert => {
                "the paper's key with the origin cells along a Hilbert curve instead of Morton"
            }
            BenchOrder::Termination => {
                "origin and estimated termination point, one interleaved Morton code \
                 (Meister et al. 2020, On Ray Reordering Techniques for Faster GPU Ray Tracing)"
            }
            BenchOrder::RayClasses => {
                "ray classes (origin cell, octant, direction cell) with cached BVH entry nodes \
                 (Hendrich et al. 2019, Ray Classification for Accelerated BVH Traversal)"
            }
            BenchOrder::LocalSort => {
                "the paper's key sorted within cache-sized windows per thread, no global sort \
                 (Afra et al. 2016, Local Shading Coherence Extraction for SIMD-Efficient Path \
                 Tracing on CPUs)"
            }
        }
    }

    /// The key it sorts by (`None` for generation and random).
    pub fn key_kind(self) -> Option<KeyKind> {
        Some(match self {
            BenchOrder::Generation | BenchOrder::Random => return None,
            BenchOrder::Clustered | BenchOrder::LocalSort => KeyKind::Paper,
            BenchOrder::OctantMorton => KeyKind::OctantMorton,
            BenchOrder::Morton => KeyKind::Morton,
            BenchOrder::Direction => KeyKind::Direction,
            BenchOrder::Hilbert => KeyKind::Hilbert,
            BenchOrder::Termination => KeyKind::TwoPoint,
            BenchOrder::RayClasses => KeyKind::RayClass,
        })
    }

    /// Parses a comma-free name; `all` is not an ordering (see [`parse_orders`]).
    pub fn parse(s: &str) -> Result<BenchOrder, UnknownOrder> {
        BenchOrder::ALL
            .into_iter()
            .find(|o| o.as_str() == s)
            .ok_or_else(|| UnknownOrder {
                name: s.to_string(),
                expected: format!("all or {}", BenchOrder::ALL.map(|o| o.as_str()).join(", ")),
            })
    }
}

impl FromStr for BenchOrder {
    type Err = UnknownOrder;
    fn from_str(s: &str) -> Result<BenchOrder, UnknownOrder> {
        BenchOrder::parse(s)
    }
}

impl From<Order> for BenchOrder {
    fn from(o: Order) -> BenchOrder {
        match o {
            Order::Generation | Order::Auto => BenchOrder::Generation,
            Order::Random => BenchOrder::Random,
            Order::Clustered => BenchOrder::Clustered,
        }
    }
}

/// A `--order` list: names, or `all` for every ordering; duplicates dropped, report order kept.
pub fn parse_orders(list: &[String]) -> Result<Vec<BenchOrder>, UnknownOrder> {
    let mut v = Vec::new();
    for s in list {
        if s == "all" {
            v.extend(BenchOrder::ALL);
        } else {
            v.push(BenchOrder::parse(s)?);
        }
    }
    Ok(BenchOrder::ALL
        .into_iter()
        .filter(|o| v.contains(o))
        .collect())
}

/// The local-sort window for this machine: the rays whose 80-byte closest-hit records fill the
/// per-core L2 cache (from `/sys/devices/system/cpu/cpu0/cache`, 1 MiB when unknown), rounded
/// down to a power of two, within 1024..=65536.
pub fn default_local_window() -> usize {
    let l2 = l2_bytes().unwrap_or(1 << 20);
    let rays = (l2 / std::mem::size_of::<crate::ray::RayHit>()).clamp(1024, 65536);
    1 << (usize::BITS - 1 - rays.leading_zeros())
}

/// Size of the unified level-2 cache of CPU 0, if the kernel says.
fn l2_bytes() -> Option<usize> {
    for i in 0..8 {
        let dir = format!("/sys/devices/system/cpu/cpu0/cache/index{i}");
        let level = std::fs::read_to_string(format!("{dir}/level")).ok()?;
        if level.trim() != "2" {
            continue;
        }
        let size = std::fs::read_to_string(format!("{dir}/size")).ok()?;
        let s = size.trim();
        let (num, mul) = match s.strip_suffix('K') {
            Some(n) => (n, 1024),
            None => match s.strip_suffix('M') {
                Some(n) => (n, 1 << 20),
                None => (s, 1),
            },
        };
        return num.parse::<usize>().ok().map(|n| n * mul);
    }
    None
}

/// [`order_stream_into`](super::order_stream_into) for any of the benchmark's orderings
/// ([`BenchOrder`]): orders one stored stream with `order` into `out` (buffers kept between
/// calls, ray-class cuts dropped): the keys of the ordering, then the one ordering engine
/// (bucket pass + in-bucket sort + cluster cutting; for `local-sort`, the sort within each
/// window of `local_window` rays).
pub fn order_stream_with(
    stream: &Stream,
    order: BenchOrder,
    params: &ClusterParams,
    bounds: &Aabb,
    salt: u64,
    local_window: usize,
    out: &mut OrderedStream,
) {
    out.classes = None;
    let out = &mut out.order;
    let rays = &stream.rays;
    let renderer = match order {
        BenchOrder::Generation => Some(Order::Generation),
        BenchOrder::Random => Some(Order::Random),
        BenchOrder::Clustered => Some(Order::Clustered),
        _ => None,
    };
    if let Some(o) = renderer {
        out.order_all(o, params, bounds, salt, rays, |r| (r.org(), r.dir()));
        return;
    }
    let Some(kind) = order.key_kind() else {
        return;
    };
    let keys = Keys::new(kind, params, bounds, rays.len());
    let shadow = stream.kind == RayKind::Shadow;
    let k: Vec<u32> = rays
        .par_iter()
        .enumerate()
        .with_min_len(4096)
        .map(|(i, r)| {
            let end = if keys.needs_end() {
                termination_point(
                    r.org(),
                    r.dir(),
                    r.tfar,
                    stream.prev_len_of(i),
                    shadow,
                    bounds,
                )
            } else {
                r.org()
            };
            keys.key(r.org(), r.dir(), end)
        })
        .collect();
    if order == BenchOrder::LocalSort {
        out.order_local(local_window, params, keys.key_bits(), rays, &k);
    } else {
        let regions = whole_regions(rays.len());
        out.order(
            Order::Clustered,
            params,
            salt,
            keys.key_bits(),
            rays,
            &k,
            &regions,
        );
    }
}

/// The cached entry cuts of every ray class of an ordered `ray-classes` stream: one cut per run
/// of equal keys (a class), built from the class's rays.
#[derive(Clone, Debug, Default)]
pub struct ClassCuts {
    /// First slot of each class, increasing.
    starts: Vec<u32>,
    cuts: Vec<EntryCut>,
}

impl ClassCuts {
    /// The cuts of the classes of `order` (keys of the ray-class key), `budget` entries at most
    /// each; empty when the BVH is not built.
    pub fn build(engines: &Engines, order: &StreamOrder<Ray>, budget: usize) -> ClassCuts {
        let Some(bvh) = engines.bvh() else {
            return ClassCuts::default();
        };
        let keys = order.keys();
        let mut starts: Vec<u32> = Vec::new();
        for (i, k) in keys.iter().enumerate() {
            if i == 0 || keys[i - 1] != *k {
                starts.push(i as u32);
            }
        }
        let recs = order.records();
        let cuts = (0..starts.len())
            .into_par_iter()
            .map(|c| {
                let s = starts[c] as usize;
                let e = starts.get(c + 1).map_or(recs.len(), |&x| x as usize);
                bvh.bvh().entry_cut(&recs[s..e], budget)
            })
            .collect();
        ClassCuts { starts, cuts }
    }

    /// Number of classes.
    pub fn len(&self) -> usize {
        self.cuts.len()
    }

    /// True if there are no classes.
    pub fn is_empty(&self) -> bool {
        self.cuts.is_empty()
    }

    /// Mean entries per cut.
    pub fn mean_entries(&self) -> f64 {
        if self.cuts.is_empty() {
            return 0.0;
        }
        self.cuts.iter().map(|c| c.len() as f64).sum::<f64>() / self.cuts.len() as f64
    }

    /// The pieces of slots `start..start + len`, one per class they touch: `(first slot, rays,
    /// that class's cut)`.
    pub fn pieces(&self, start: u32, len: u32) -> Vec<(u32, u32, &EntryCut)> {
        let end = start + len;
        let mut c = self
            .starts
            .partition_point(|&s| s <= start)
            .saturating_sub(1);
        let mut at = start;
        let mut out = Vec::new();
        while at < end && c < self.cuts.len() {
            let class_end = self.starts.get(c + 1).copied().unwrap_or(u32::MAX);
            let e = end.min(class_end);
            if e > at {
                out.push((at, e - at, &self.cuts[c]));
            }
            at = e;
            c += 1;
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rayfile::RayLabel;
    use glam::Vec3;

    fn stream(n: usize, shadow: bool) -> Stream {
        let rays = (0..n)
            .map(|i| {
                let f = i as f32;
                Ray::new(
                    Vec3::new((f * 0.37).fract(), (f * 0.71).fract(), (f * 0.13).fract()),
                    Vec3::new((f * 1.3).sin(), (f * 0.7).cos(), (f * 0.3).sin() - 0.2),
                    0.0,
                    if shadow { 0.5 } else { f32::INFINITY },
                    0,
                )
            })
            .collect();
        let label = if shadow {
            RayLabel::Shadow(1)
        } else {
            RayLabel::Bounce(1)
        };
        Stream {
            prev_len: (0..n).map(|i| 0.1 + (i % 7) as f32 * 0.1).collect(),
            ..Stream::new(label, rays)
        }
    }

    /// Every ordering permutes the stream, its clusters partition the slots within the size
    /// limit, and the sorted orderings group equal keys together.
    #[test]
    fn every_ordering_is_a_permutation_cut_into_clusters() {
        let bounds = Aabb {
            min: Vec3::ZERO,
            max: Vec3::ONE,
        };
        let params = ClusterParams::default();
        for shadow in [false, true] {
            let s = stream(20_000, shadow);
            for order in BenchOrder::ALL {
                let mut ordered = OrderedStream::default();
                order_stream_with(&s, order, &params, &bounds, 3, 4096, &mut ordered);
                let o = &ordered.order;
                let mut ids: Vec<u32> = o.records().iter().map(|r| r.id).collect();
                ids.sort_unstable();
                assert!(
                    ids.iter().enumerate().all(|(i, &x)| i as u32 == x),
                    "{order:?}"
                );
                let mut next = 0;
                for c in o.clusters() {
                    assert_eq!(c.start, next, "{order:?}");
                    assert!(c.len > 0 && c.len <= params.max_cluster);
                    next += c.len;
                }
                assert_eq!(next as usize, s.rays.len());
                if order.key_kind().is_some() && order != BenchOrder::LocalSort {
                    assert!(
                        o.keys().windows(2).all(|w| w[0] <= w[1]),
                        "{order:?} sorted"
                    );
                }
            }
        }
    }

    #[test]
    fn names_parse_back_and_all_expands() {
        for o in BenchOrder::ALL {
            assert_eq!(BenchOrder::parse(o.as_str()), Ok(o));
            assert!(!o.reference().is_empty());
        }
        let v = parse_orders(&["random".into(), "all".into()]).unwrap();
        assert_eq!(v, BenchOrder::ALL.to_vec());
        let v = parse_orders(&["hilbert".into(), "generation".into()]).unwrap();
        assert_eq!(v, vec![BenchOrder::Generation, BenchOrder::Hilbert]);
        let e = parse_orders(&["zigzag".into()]).unwrap_err();
        assert_eq!(e.name, "zigzag");
        assert!(e.expected.starts_with("all or ") && e.expected.contains("local-sort"));
        let w = default_local_window();
        assert!(w.is_power_of_two() && (1024..=65536).contains(&w));
    }

    #[test]
    fn class_pieces_split_a_range_at_class_starts() {
        let cuts = ClassCuts {
            starts: vec![0, 10, 25],
            cuts: vec![EntryCut::root(), EntryCut::root(), EntryCut::root()],
        };
        let p: Vec<(u32, u32)> = cuts.pieces(5, 30).iter().map(|x| (x.0, x.1)).collect();
        assert_eq!(p, vec![(5, 5), (10, 15), (25, 10)]);
        let p: Vec<(u32, u32)> = cuts.pieces(12, 3).iter().map(|x| (x.0, x.1)).collect();
        assert_eq!(p, vec![(12, 3)]);
    }
}

//! Ordering a stored ray stream: generation, random or clustered, and cutting it into clusters.

use super::key::{ClusterParams, KeyBuilder};
use super::radix::{radix_sort_by, radix_sort_pairs};
use crate::scene::Aabb;
use glam::Vec3;
use rayon::prelude::*;
use std::str::FromStr;

/// The order in which a stored stream is traced (`--order`).
///
/// ```
/// use clustray::cluster::Order;
/// let o: Order = "clustered".parse().unwrap();
/// assert_eq!(o, Order::Clustered);
/// assert_eq!(o.as_str(), "clustered");
/// assert!("sideways".parse::<Order>().unwrap_err().contains("sideways"));
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Order {
    /// As spawned: pixel order.
    Generation,
    /// A deterministic shuffle (the incoherent baseline).
    Random,
    /// The paper's clusters: (direction cell, origin cell).
    #[default]
    Clustered,
}

impl FromStr for Order {
    type Err = String;
    fn from_str(s: &str) -> Result<Order, String> {
        match s {
            "generation" => Ok(Order::Generation),
            "random" => Ok(Order::Random),
            "clustered" => Ok(Order::Clustered),
            _ => Err(format!(
                "unknown order '{s}' (expected generation, random or clustered)"
            )),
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
}

impl OrderStats {
    /// Mean rays per cluster.
    pub fn mean_cluster(&self) -> f64 {
        if self.clusters == 0 {
            0.0
        } else {
            self.rays as f64 / self.clusters as f64
        }
    }
}

/// The result of ordering a stream of `n` rays: which source ray goes to each slot, and the
/// clusters over the slots.
#[derive(Clone, Debug)]
pub struct Ordering {
    /// `perm[slot]` = source (generation) index; `None` = identity.
    pub perm: Option<Vec<u32>>,
    /// Work units over the slots, in slot order.
    pub clusters: Vec<Cluster>,
    /// Counts for the render summary and the benchmarks.
    pub stats: OrderStats,
}

/// 64-bit mix (SplitMix64 finaliser) for the random order's keys.
#[inline]
fn mix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58476d1ce4e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d049bb133111eb);
    z ^ (z >> 31)
}

impl Ordering {
    /// Orders `n` rays. `ray(i)` gives origin and direction of source ray `i`; `salt` varies the
    /// random order between streams (e.g. the depth).
    pub fn compute<F>(
        order: Order,
        params: &ClusterParams,
        bounds: &Aabb,
        n: usize,
        salt: u64,
        ray: F,
    ) -> Ordering
    where
        F: Fn(usize) -> (Vec3, Vec3) + Sync,
    {
        let fixed_chunks = |n: usize| -> Vec<Cluster> {
            let step = params.max_cluster.max(1) as usize;
            (0..n)
                .step_by(step)
                .map(|s| Cluster {
                    start: s as u32,
                    len: (n - s).min(step) as u32,
                })
                .collect()
        };
        match order {
            Order::Generation => {
                let clusters = fixed_chunks(n);
                Ordering {
                    perm: None,
                    stats: OrderStats {
                        rays: n,
                        clusters: clusters.len(),
                        max_cluster: clusters.iter().map(|c| c.len as usize).max().unwrap_or(0),
                        distinct_keys: 0,
                    },
                    clusters,
                }
            }
            Order::Random => {
                let s = mix64(salt);
                let mut packed: Vec<u64> = (0..n as u32)
                    .into_par_iter()
                    .map(|i| mix64(i as u64 ^ s) << 32 | i as u64)
                    .collect();
                radix_sort_by(&mut packed, 32, 32, |&p| p);
                let perm: Vec<u32> = packed.into_par_iter().map(|p| p as u32).collect();
                let clusters = fixed_chunks(n);
                Ordering {
                    perm: Some(perm),
                    stats: OrderStats {
                        rays: n,
                        clusters: clusters.len(),
                        max_cluster: clusters.iter().map(|c| c.len as usize).max().unwrap_or(0),
                        distinct_keys: 0,
                    },
                    clusters,
                }
            }
            Order::Clustered => {
                let kb = KeyBuilder::new(params, bounds, n);
                let (perm, clusters, distinct) = if kb.key_bits() <= 32 {
                    // Key and index packed in one u64: half the bytes to move.
                    let mut packed: Vec<u64> = (0..n as u32)
                        .into_par_iter()
                        .map(|i| {
                            let (o, d) = ray(i as usize);
                            kb.key(o, d) << 32 | i as u64
                        })
                        .collect();
                    radix_sort_by(&mut packed, 32, kb.key_bits(), |&p| p);
                    let (clusters, distinct) = cut_clusters(&packed, |p| p >> 32, params);
                    let perm: Vec<u32> = packed.into_par_iter().map(|p| p as u32).collect();
                    (perm, clusters, distinct)
                } else {
                    let mut pairs: Vec<(u64, u32)> = (0..n as u32)
                        .into_par_iter()
                        .map(|i| {
                            let (o, d) = ray(i as usize);
                            (kb.key(o, d), i)
                        })
                        .collect();
                    radix_sort_pairs(&mut pairs, kb.key_bits());
                    let (clusters, distinct) = cut_clusters(&pairs, |p| p.0, params);
                    let perm: Vec<u32> = pairs.into_par_iter().map(|p| p.1).collect();
                    (perm, clusters, distinct)
                };
                Ordering {
                    perm: Some(perm),
                    stats: OrderStats {
                        rays: n,
                        clusters: clusters.len(),
                        max_cluster: clusters.iter().map(|c| c.len as usize).max().unwrap_or(0),
                        distinct_keys: distinct,
                    },
                    clusters,
                }
            }
        }
    }

    /// Source index of `slot`.
    #[inline]
    pub fn source(&self, slot: usize) -> usize {
        match &self.perm {
            None => slot,
            Some(p) => p[slot] as usize,
        }
    }

    /// `inverse()[source] = slot`; `None` for the identity.
    pub fn inverse(&self) -> Option<Vec<u32>> {
        let perm = self.perm.as_ref()?;
        let mut inv = vec![0u32; perm.len()];
        for (slot, &src) in perm.iter().enumerate() {
            inv[src as usize] = slot as u32;
        }
        Some(inv)
    }
}

/// Runs of equal keys become clusters; runs longer than `max_cluster` are split into nearly
/// equal parts, and consecutive runs shorter than `min_cluster` are merged (they are Morton
/// neighbours in the same direction cell, or adjacent direction cells).
fn cut_clusters<T>(
    sorted: &[T],
    key: impl Fn(&T) -> u64,
    params: &ClusterParams,
) -> (Vec<Cluster>, usize) {
    let max = params.max_cluster.max(1) as usize;
    let min = params.min_cluster as usize;
    let mut out: Vec<Cluster> = Vec::new();
    let mut distinct = 0usize;
    let mut pending: Option<Cluster> = None;
    let mut i = 0usize;
    while i < sorted.len() {
        let k = key(&sorted[i]);
        let mut j = i + 1;
        while j < sorted.len() && key(&sorted[j]) == k {
            j += 1;
        }
        distinct += 1;
        let len = j - i;
        if len >= min {
            if let Some(p) = pending.take() {
                out.push(p);
            }
            let parts = len.div_ceil(max);
            let base = len / parts;
            let extra = len % parts;
            let mut s = i;
            for k in 0..parts {
                let l = base + usize::from(k < extra);
                out.push(Cluster {
                    start: s as u32,
                    len: l as u32,
                });
                s += l;
            }
        } else {
            // Merge with the pending small clusters, but never beyond `max`.
            if pending.is_some_and(|p| p.len as usize + len > max) {
                out.extend(pending.take());
            }
            let p = pending.get_or_insert(Cluster {
                start: i as u32,
                len: 0,
            });
            p.len += len as u32;
            if p.len as usize >= min {
                out.push(*p);
                pending = None;
            }
        }
        i = j;
    }
    if let Some(p) = pending {
        out.push(p);
    }
    (out, distinct)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn is_permutation(perm: &[u32]) -> bool {
        let mut seen = vec![false; perm.len()];
        perm.iter().all(|&p| {
            let ok = (p as usize) < seen.len() && !seen[p as usize];
            if ok {
                seen[p as usize] = true;
            }
            ok
        })
    }

    #[test]
    fn clusters_partition_the_stream() {
        let n = 50_000;
        let bounds = Aabb {
            min: Vec3::ZERO,
            max: Vec3::ONE,
        };
        let params = ClusterParams::default();
        for order in Order::ALL {
            let o = Ordering::compute(order, &params, &bounds, n, 3, |i| {
                let f = i as f32;
                (
                    Vec3::new((f * 0.37).fract(), (f * 0.71).fract(), 0.5),
                    Vec3::new((f * 1.3).sin(), (f * 0.7).cos(), 0.3),
                )
            });
            let mut next = 0u32;
            for c in &o.clusters {
                assert_eq!(c.start, next);
                assert!(c.len > 0);
                assert!(c.len <= params.max_cluster);
                next += c.len;
            }
            assert_eq!(next as usize, n);
            if let Some(p) = &o.perm {
                assert!(is_permutation(p));
            }
        }
    }

    #[test]
    fn merged_clusters_respect_the_maximum() {
        // Found by the ray_order fuzz target: 9 rays along +x and 9 along -x with
        // min = max = 10 were merged into one cluster of 18.
        let params = ClusterParams {
            min_cluster: 10,
            max_cluster: 10,
            ..ClusterParams::default()
        };
        let o = Ordering::compute(Order::Clustered, &params, &Aabb::EMPTY, 18, 0, |i| {
            (Vec3::ZERO, if i < 9 { Vec3::X } else { -Vec3::X })
        });
        assert!(o.clusters.iter().all(|c| c.len <= 10), "{:?}", o.clusters);
        assert_eq!(o.clusters.iter().map(|c| c.len).sum::<u32>(), 18);
    }

    #[test]
    fn nan_rays_still_give_a_permutation() {
        let o = Ordering::compute(
            Order::Clustered,
            &ClusterParams::default(),
            &Aabb::EMPTY,
            1000,
            0,
            |i| {
                if i % 3 == 0 {
                    (Vec3::NAN, Vec3::NAN)
                } else {
                    (Vec3::splat(i as f32), Vec3::new(1.0, f32::INFINITY, 0.0))
                }
            },
        );
        assert!(is_permutation(o.perm.as_deref().unwrap()));
    }
}

//! The one ordered ray stream: born rays → order → clusters, for the renderer, the benchmark and
//! the C ABI alike.
//!
//! A stage that spawns rays (the renderer's shading, a caller's batch) writes them into a *born
//! buffer* in runs (`regions`: one run per task that spawned them, each run packed at its start),
//! together with each ray's cluster key, computed where the ray is born. [`StreamOrder::order`]
//! then moves the live records of those runs into slot order:
//! - **generation**: born order (the runs packed together), cut into work units of
//!   `max_cluster` rays;
//! - **random**: by a hash of the born index, cut the same way;
//! - **clustered**: by the paper's key (origin cell, direction cell; [`super::KeyBuilder`]), then
//!   cut into clusters at key changes ([`ClusterParams::max_cluster`] splits, `min_cluster`
//!   merges Morton neighbours).
//!
//! Only compact (key, born index) pairs are sorted — the paper's "reference to cluster" table:
//! one pass puts them into 256 buckets by the key's top 8 bits, each bucket is sorted on the rest
//! of the key while it sits in cache, and then each record is copied once, from its born place
//! into its slot. Cluster tasks read their rays in sequence, and the sort is stable, so the
//! result does not depend on the thread count.

use super::key::ClusterParams;
use super::order::{Cluster, Order, OrderStats};
use super::radix::{radix_sort_u64, radix_sort_u64_serial};
use super::KeyBuilder;
use crate::scene::Aabb;
use glam::Vec3;
use rayon::prelude::*;

/// 64-bit mix (SplitMix64 finaliser) for the random order's keys.
#[inline]
fn mix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58476d1ce4e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d049bb133111eb);
    z ^ (z >> 31)
}

/// Bits of the key that pick a record's bucket in the one pass over the stream (256 buckets:
/// 256 write streams stay within the TLB and the staging buffers within L1).
const BUCKET_BITS: u32 = 8;
const BUCKETS: usize = 1 << BUCKET_BITS;
/// Live rays per chunk of the parallel bucket pass (at least).
const MIN_CHUNK: usize = 1 << 13;

/// The order of one stream: its records moved into slot order, the key of every slot, and the
/// clusters (work units) over the slots. Its buffers are kept between calls, so ordering every
/// depth of every pass allocates nothing once they have grown.
///
/// Ordering sorts 8-byte (key, born index) pairs — into buckets by the top 8 bits of the key
/// (for the clustered order, a coarse origin region), then each bucket on the rest of the key
/// where it is small enough to stay in cache — and copies each live record once, into its slot.
/// Cluster tasks then read their rays in sequence.
#[derive(Clone, Debug, Default)]
pub struct StreamOrder<T> {
    ordered: Vec<T>,
    keys: Vec<u32>,
    /// (key, born index) pairs, sorted into slot order before the records move.
    pairs: Vec<u64>,
    runs: Vec<u32>,
    clusters: Vec<Cluster>,
    stats: OrderStats,
}

/// Makes `v` `n` long; only elements beyond its old length are written (the caller overwrites
/// every element anyway).
fn resize_for_overwrite<T: Copy + Send + Sync>(v: &mut Vec<T>, n: usize, fill: T) {
    if v.capacity() < n {
        // Every slot is overwritten: start afresh rather than copy the old values over.
        *v = Vec::new();
    }
    crate::memory::resize_parallel(v, n, || fill);
}

/// The key a record has in `order` (0 for generation), from its born index.
#[inline]
fn key_of(order: Order, salt_key: u64, keys: &[u32], born: usize) -> u32 {
    match order {
        Order::Generation | Order::Auto => 0,
        Order::Random => mix64(born as u64 ^ salt_key) as u32,
        Order::Clustered => keys[born],
    }
}

impl<T: Copy + Default + Send + Sync> StreamOrder<T> {
    /// An empty order.
    pub fn new() -> StreamOrder<T> {
        StreamOrder {
            ordered: Vec::new(),
            keys: Vec::new(),
            pairs: Vec::new(),
            runs: Vec::new(),
            clusters: Vec::new(),
            stats: OrderStats::default(),
        }
    }

    /// Gives the buffers room for streams of up to `n` records (the keys and the sort's pairs
    /// too when `keyed`: every order but generation), written once on every worker, so that no
    /// later call grows them. Why: growing a buffer means fresh pages, and their first touch
    /// cost ~1.3 ms per MB on the machines measured; a renderer that orders a smaller stream
    /// first (the shadow rays of depth 0) would pay for the slots twice, and in one thread
    /// (BENCHMARKS.md, "first touch").
    pub fn reserve(&mut self, n: usize, keyed: bool) {
        fn room<X: Copy + Send + Sync>(v: &mut Vec<X>, n: usize, fill: X) {
            if v.capacity() < n {
                resize_for_overwrite(v, n, fill);
                v.clear();
            }
        }
        room(&mut self.ordered, n, T::default());
        if keyed {
            room(&mut self.keys, n, 0);
            room(&mut self.pairs, n, 0);
        }
    }

    /// Orders the live records of `born`. `regions` lists the runs of `born` that hold records
    /// (`start`, `len` live records), in born order; `keys` is indexed like `born` and read only
    /// for the clustered order (`key_bits` significant bits, at most 32). `salt` varies the
    /// random order between streams. The records may be of another type `U` that converts into
    /// `T` (a caller ordering two kinds of records into one set of slots, one after the other).
    #[allow(clippy::too_many_arguments)]
    pub fn order<U>(
        &mut self,
        order: Order,
        params: &ClusterParams,
        salt: u64,
        key_bits: u32,
        born: &[U],
        keys: &[u32],
        regions: &[Cluster],
    ) where
        U: Copy + Sync,
        T: From<U>,
    {
        let n: usize = regions.iter().map(|r| r.len as usize).sum();
        // Every slot is overwritten below: only growth writes the fill value.
        resize_for_overwrite(&mut self.ordered, n, T::default());
        self.clusters.clear();
        let salt_key = mix64(salt);
        let order = if order == Order::Auto {
            Order::Generation
        } else {
            order
        };
        let key_bits = match order {
            Order::Generation | Order::Auto => 0,
            Order::Random => 32,
            Order::Clustered => key_bits.min(32),
        };
        let (mut largest_bucket, mut buckets_used) = (0, 0);
        if order == Order::Generation {
            // Born order: each region's records packed after the previous region's.
            let parts = split_by_len(&mut self.ordered, regions.iter().map(|r| r.len as usize));
            regions
                .par_iter()
                .zip(parts)
                .with_min_len(64)
                .for_each(|(r, out)| {
                    let from = &born[r.start as usize..(r.start + r.len) as usize];
                    for (o, &b) in out.iter_mut().zip(from) {
                        *o = T::from(b);
                    }
                });
            self.keys.clear();
            fixed_chunks(n, params.max_cluster, &mut self.clusters);
        } else {
            resize_for_overwrite(&mut self.keys, n, 0);
            let key = |i: usize| key_of(order, salt_key, keys, i);
            (largest_bucket, buckets_used) = bucket_pass(
                born,
                regions,
                key_bits,
                &key,
                &mut self.pairs,
                &mut self.ordered,
                &mut self.keys,
            );
            if order == Order::Clustered {
                find_runs(&self.keys, &mut self.runs);
                cut_clusters(&self.runs, n, params, &mut self.clusters);
            } else {
                fixed_chunks(n, params.max_cluster, &mut self.clusters);
            }
        }
        let distinct = if order == Order::Clustered {
            self.runs.len()
        } else {
            0
        };
        self.stats = OrderStats::of(n, &self.clusters, distinct);
        self.stats.largest_bucket = largest_bucket;
        self.stats.buckets_used = buckets_used;
    }

    /// Orders all of `items` (born index = position), computing their keys from `ray(item)` =
    /// (origin, direction) with a [`KeyBuilder`] over `bounds`. For callers that hold a whole
    /// stream at once (the benchmark's stored streams, a C caller's batch); the renderer computes
    /// keys where rays are born and calls [`StreamOrder::order`].
    pub fn order_all<F>(
        &mut self,
        order: Order,
        params: &ClusterParams,
        bounds: &Aabb,
        salt: u64,
        items: &[T],
        ray: F,
    ) where
        F: Fn(&T) -> (Vec3, Vec3) + Sync,
    {
        let kb = KeyBuilder::new(params, bounds, items.len());
        let keys: Vec<u32> = if order == Order::Clustered {
            const CHUNK: usize = 4096;
            let mut keys = vec![0u32; items.len()];
            keys.par_chunks_mut(CHUNK)
                .zip(items.par_chunks(CHUNK))
                .for_each(|(k, it)| kb.keys_into(it, k, &ray));
            keys
        } else {
            Vec::new()
        };
        let regions = whole_regions(items.len());
        self.order(order, params, salt, kb.key_bits(), items, &keys, &regions);
    }

    /// Orders all of `born` (born index = position) by `keys` (`key_bits` significant bits)
    /// within consecutive windows of `window` rays, with no pass over the whole stream:
    /// cache-sized local sorts, one task per window, each sorting its window stably and
    /// cutting it into clusters of equal keys as the clustered order does. A ray never leaves
    /// its window, so the windows can be sorted where they are produced (per thread).
    pub fn order_local(
        &mut self,
        window: usize,
        params: &ClusterParams,
        key_bits: u32,
        born: &[T],
        keys: &[u32],
    ) {
        let n = born.len().min(keys.len());
        let w = window.max(1);
        let key_bits = key_bits.min(32);
        resize_for_overwrite(&mut self.ordered, n, T::default());
        resize_for_overwrite(&mut self.keys, n, 0);
        self.clusters.clear();
        let mask = if key_bits >= 32 {
            u32::MAX
        } else {
            (1u32 << key_bits) - 1
        };
        let parts: Vec<(Vec<Cluster>, usize)> = self
            .ordered
            .par_chunks_mut(w)
            .zip(self.keys.par_chunks_mut(w))
            .enumerate()
            .map(|(ci, (out, out_keys))| {
                let base = ci * w;
                let mut words: Vec<u64> = (0..out.len())
                    .map(|i| ((keys[base + i] & mask) as u64) << 32 | i as u64)
                    .collect();
                radix_sort_u64(&mut words, &mut Vec::new(), 32, key_bits);
                for ((r, k), w) in out.iter_mut().zip(out_keys.iter_mut()).zip(&words) {
                    let i = base + *w as u32 as usize;
                    *r = born[i];
                    *k = keys[i] & mask;
                }
                let mut runs = Vec::new();
                for (i, k) in out_keys.iter().enumerate() {
                    if i == 0 || out_keys[i - 1] != *k {
                        runs.push(i as u32);
                    }
                }
                let mut clusters = Vec::new();
                cut_clusters(&runs, out.len(), params, &mut clusters);
                for c in &mut clusters {
                    c.start += base as u32;
                }
                (clusters, runs.len())
            })
            .collect();
        let mut distinct = 0;
        for (c, runs) in parts {
            self.clusters.extend(c);
            distinct += runs;
        }
        self.runs.clear();
        self.stats = OrderStats::of(n, &self.clusters, distinct);
    }

    /// Number of slots (live records ordered).
    pub fn len(&self) -> usize {
        self.ordered.len()
    }

    /// True if no record was ordered.
    pub fn is_empty(&self) -> bool {
        self.ordered.is_empty()
    }

    /// The records in slot order.
    pub fn records(&self) -> &[T] {
        &self.ordered
    }

    /// The records of one cluster, in slot order.
    #[inline]
    pub fn cluster(&self, c: &Cluster) -> &[T] {
        &self.ordered[c.start as usize..(c.start + c.len) as usize]
    }

    /// The key of every slot (empty for the generation order).
    pub fn keys(&self) -> &[u32] {
        &self.keys
    }

    /// The work units over the slots, in slot order; they partition the slots.
    pub fn clusters(&self) -> &[Cluster] {
        &self.clusters
    }

    /// Size statistics of the last ordering.
    pub fn stats(&self) -> OrderStats {
        self.stats
    }
}

/// Moves the live records of `born` (with their keys) into `out` / `out_keys` sorted stably by
/// the `key_bits` low bits of their key. Only compact (key, born index) pairs are sorted: one
/// pass puts them into 256 buckets by the key's top bits, each bucket is then sorted on the rest
/// of the key while it sits in cache, and each record is copied once, from its born place
/// straight into its slot. Returns the size of the largest bucket and the buckets used.
fn bucket_pass<U, T, K>(
    born: &[U],
    regions: &[Cluster],
    key_bits: u32,
    key: &K,
    pairs: &mut Vec<u64>,
    out: &mut [T],
    out_keys: &mut [u32],
) -> (usize, usize)
where
    U: Copy + Sync,
    T: Copy + Default + Send + Sync + From<U>,
    K: Fn(usize) -> u32 + Sync,
{
    let n = out.len();
    if n == 0 {
        return (0, 0);
    }
    let digit_bits = key_bits.min(BUCKET_BITS);
    let shift = key_bits - digit_bits;
    let mask = (1u32 << digit_bits) - 1;
    let digit = |k: u32| ((k >> shift) & mask) as usize;
    // Chunks of consecutive regions, in born order.
    let target = n
        .div_ceil(rayon::current_num_threads().max(1) * 4)
        .max(MIN_CHUNK);
    let mut chunks: Vec<&[Cluster]> = Vec::new();
    let (mut first, mut acc) = (0usize, 0usize);
    for (i, r) in regions.iter().enumerate() {
        acc += r.len as usize;
        if acc >= target {
            chunks.push(&regions[first..=i]);
            first = i + 1;
            acc = 0;
        }
    }
    if first < regions.len() {
        chunks.push(&regions[first..]);
    }
    let counts: Vec<[u32; BUCKETS]> = chunks
        .par_iter()
        .map(|rs| {
            let mut h = [0u32; BUCKETS];
            for r in rs.iter() {
                for i in r.start as usize..(r.start + r.len) as usize {
                    h[digit(key(i))] += 1;
                }
            }
            h
        })
        .collect();
    // Destination segments of the pairs: digit-major, chunk-minor (stable).
    resize_for_overwrite(pairs, n, 0);
    let mut segs: Vec<Vec<&mut [u64]>> = (0..chunks.len())
        .map(|_| Vec::with_capacity(BUCKETS))
        .collect();
    let mut rest: &mut [u64] = pairs;
    let mut bucket_len = [0usize; BUCKETS];
    for d in 0..BUCKETS {
        for (c, h) in counts.iter().enumerate() {
            let len = h[d] as usize;
            bucket_len[d] += len;
            let (a, tail) = std::mem::take(&mut rest).split_at_mut(len);
            segs[c].push(a);
            rest = tail;
        }
    }
    chunks
        .par_iter()
        .zip(segs.par_iter_mut())
        .for_each(|(rs, segs)| {
            let mut fill = [0u32; BUCKETS];
            for r in rs.iter() {
                for i in r.start as usize..(r.start + r.len) as usize {
                    let k = key(i);
                    let d = digit(k);
                    segs[d][fill[d] as usize] = (k as u64) << 32 | i as u64;
                    fill[d] += 1;
                }
            }
        });
    drop(segs);
    // Each bucket: sort its pairs on the key bits below its digit, then copy its records.
    let mut buckets: Vec<(&mut [u64], &mut [T], &mut [u32])> = Vec::with_capacity(BUCKETS);
    let (mut rest_p, mut rest, mut rest_k): (&mut [u64], &mut [T], &mut [u32]) =
        (pairs, out, out_keys);
    for &len in &bucket_len {
        let (p, tp) = std::mem::take(&mut rest_p).split_at_mut(len);
        let (a, ta) = std::mem::take(&mut rest).split_at_mut(len);
        let (b, tb) = std::mem::take(&mut rest_k).split_at_mut(len);
        buckets.push((p, a, b));
        rest_p = tp;
        rest = ta;
        rest_k = tb;
    }
    buckets
        .into_par_iter()
        .filter(|(p, _, _)| !p.is_empty())
        .for_each_init(Vec::new, |scratch: &mut Vec<u64>, (p, recs, ks)| {
            // In place: the bucket's pairs are in cache from being written.
            radix_sort_u64_serial(p, scratch, 32, shift);
            for ((r, k), &w) in recs.iter_mut().zip(ks.iter_mut()).zip(p.iter()) {
                *r = T::from(born[w as u32 as usize]);
                *k = (w >> 32) as u32;
            }
        });
    let used = bucket_len.iter().filter(|&&l| l > 0).count();
    (bucket_len.into_iter().max().unwrap_or(0), used)
}

/// Runs covering a born buffer of `n` rays without holes, in pieces a parallel key pass can
/// share out.
pub fn whole_regions(n: usize) -> Vec<Cluster> {
    const PIECE: usize = 1 << 14;
    (0..n)
        .step_by(PIECE)
        .map(|s| Cluster {
            start: s as u32,
            len: (n - s).min(PIECE) as u32,
        })
        .collect()
}

/// Cuts `items` into consecutive mutable parts of the given lengths (which must not exceed it).
pub fn split_by_len<T>(mut items: &mut [T], lens: impl Iterator<Item = usize>) -> Vec<&mut [T]> {
    let mut out = Vec::with_capacity(lens.size_hint().0);
    for len in lens {
        let len = len.min(items.len());
        let (head, tail) = std::mem::take(&mut items).split_at_mut(len);
        out.push(head);
        items = tail;
    }
    out
}

/// Cuts `items` into the disjoint parts of `clusters` (which partition a prefix of it, in order).
pub fn split_clusters<'a, T>(items: &'a mut [T], clusters: &[Cluster]) -> Vec<&'a mut [T]> {
    split_by_len(items, clusters.iter().map(|c| c.len as usize))
}

/// Work units of at most `max` slots over `n` slots.
fn fixed_chunks(n: usize, max: u32, out: &mut Vec<Cluster>) {
    let step = max.max(1) as usize;
    out.extend((0..n).step_by(step).map(|s| Cluster {
        start: s as u32,
        len: (n - s).min(step) as u32,
    }));
}

/// The first slot of every run of equal keys, in parallel.
fn find_runs(keys: &[u32], runs: &mut Vec<u32>) {
    runs.clear();
    if keys.is_empty() {
        return;
    }
    let chunk = keys
        .len()
        .div_ceil(rayon::current_num_threads().max(1) * 4)
        .max(1 << 14);
    let parts: Vec<Vec<u32>> = keys
        .par_chunks(chunk)
        .enumerate()
        .map(|(ci, c)| {
            let base = ci * chunk;
            let mut prev = if base == 0 {
                None
            } else {
                Some(keys[base - 1])
            };
            let mut v = Vec::new();
            for (i, &k) in c.iter().enumerate() {
                if prev != Some(k) {
                    v.push((base + i) as u32);
                    prev = Some(k);
                }
            }
            v
        })
        .collect();
    runs.reserve(parts.iter().map(Vec::len).sum());
    for p in parts {
        runs.extend(p);
    }
}

/// Runs of equal keys become clusters; runs longer than `max_cluster` are split into nearly
/// equal parts, and consecutive runs shorter than `min_cluster` are merged (they are Morton
/// neighbours in the same direction cell, or adjacent direction cells), never beyond
/// `max_cluster`.
fn cut_clusters(runs: &[u32], n: usize, params: &ClusterParams, out: &mut Vec<Cluster>) {
    let max = params.max_cluster.max(1) as usize;
    let min = params.min_cluster as usize;
    let mut pending: Option<Cluster> = None;
    for (r, &i) in runs.iter().enumerate() {
        let i = i as usize;
        let j = runs.get(r + 1).map_or(n, |&x| x as usize);
        let len = j - i;
        if len >= min {
            out.extend(pending.take());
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
    }
    out.extend(pending);
}

#[cfg(test)]
mod tests;

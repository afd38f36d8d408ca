//! Parallel, stable LSD radix sort on a bit range of a key.
//!
//! Each pass: every chunk of the input counts its digits (in parallel); a prefix sum over
//! (digit, chunk) gives each chunk a disjoint output segment per digit; the output slice is cut
//! into those segments with `split_at_mut`, so every chunk scatters into its own segments in
//! parallel in safe code. Stability makes the result independent of the chunking, hence of
//! the thread count. A pass in which every item has the same digit moves nothing and is
//! skipped. The scratch buffer is the caller's, so a renderer that sorts every depth of every
//! pass allocates it once.

use rayon::prelude::*;

/// Bits per digit: 2^11 buckets keep three passes for keys of up to 33 bits while each chunk's
/// 2048 write cursors still fit in L1.
const DIGIT_BITS: u32 = 8;
const BUCKETS: usize = 1 << DIGIT_BITS;
/// Below this many items per chunk, parallel chunks cost more than they save.
const MIN_CHUNK: usize = 1 << 14;

/// Sorts `pairs` by `key & ((1 << bits) - 1)`, stably. `bits` up to 64.
pub fn radix_sort_pairs(pairs: &mut Vec<(u64, u32)>, bits: u32) {
    let mut scratch = Vec::new();
    radix_sort_by(pairs, &mut scratch, 0, bits, |p| p.0);
}

/// Sorts packed `u64`s stably by their bits `[lo, lo + bits)`, with a reused scratch buffer.
///
/// Packing a 32-bit key and a 32-bit index into one `u64` (key high) and sorting on bits 32..64
/// moves half the bytes of a `(u64, u32)` pair.
pub fn radix_sort_u64(items: &mut Vec<u64>, scratch: &mut Vec<u64>, lo: u32, bits: u32) {
    radix_sort_by(items, scratch, lo, bits, |&p| p);
}

/// Sorts `items` stably by the bits `[lo, lo + bits)` of `key(item)`; `scratch` is resized to
/// the input length and its contents are overwritten.
pub fn radix_sort_by<T, K>(items: &mut Vec<T>, scratch: &mut Vec<T>, lo: u32, bits: u32, key: K)
where
    T: Copy + Default + Send + Sync,
    K: Fn(&T) -> u64 + Sync,
{
    let n = items.len();
    let bits = bits.min(64);
    if n <= 1 || bits == 0 || lo >= 64 {
        return;
    }
    let passes = bits.div_ceil(DIGIT_BITS);
    let threads = rayon::current_num_threads().max(1);
    let chunk = n.div_ceil(threads * 2).max(MIN_CHUNK);
    if scratch.len() < n {
        scratch.resize(n, T::default());
    }
    scratch.truncate(n);
    let mut in_items = true;
    for pass in 0..passes {
        let shift = lo + pass * DIGIT_BITS;
        if shift >= 64 {
            break;
        }
        // The last pass may cover fewer than DIGIT_BITS bits: bits above `lo + bits` must not
        // take part in the order.
        let width = (bits - pass * DIGIT_BITS).min(DIGIT_BITS);
        let mask = (1usize << width) - 1;
        let digit = |t: &T| ((key(t) >> shift) as usize) & mask;
        let (src, dst): (&[T], &mut [T]) = if in_items {
            (items, scratch)
        } else {
            (scratch, items)
        };
        let counts: Vec<Vec<u32>> = src
            .par_chunks(chunk)
            .map(|c| {
                let mut h = vec![0u32; BUCKETS];
                for t in c {
                    h[digit(t)] += 1;
                }
                h
            })
            .collect();
        let first = digit(&src[0]);
        if counts.iter().map(|h| h[first] as usize).sum::<usize>() == n {
            // Every item has the same digit in this pass: nothing moves.
            continue;
        }
        // Cut the destination into (digit-major, chunk-minor) segments.
        let mut segments: Vec<Vec<&mut [T]>> = (0..counts.len())
            .map(|_| Vec::with_capacity(BUCKETS))
            .collect();
        let mut rest: &mut [T] = dst;
        for d in 0..BUCKETS {
            for (c, h) in counts.iter().enumerate() {
                let (seg, tail) = std::mem::take(&mut rest).split_at_mut(h[d] as usize);
                segments[c].push(seg);
                rest = tail;
            }
        }
        src.par_chunks(chunk)
            .zip(segments.par_iter_mut())
            .for_each(|(c, segs)| scatter(c, segs, &digit));
        in_items = !in_items;
    }
    if !in_items {
        std::mem::swap(items, scratch);
    }
}

/// Sorts `items` stably by the bits `[lo, lo + bits)`, on the calling thread, with `scratch`
/// (any contents) as the second buffer: [`radix_sort_u64`] for the small runs sorted inside an
/// already parallel loop (the buckets of a stream order, thousands of items each), where a
/// nested parallel sort's per-call allocations and task plumbing cost more than the sort.
pub fn radix_sort_u64_serial(items: &mut [u64], scratch: &mut Vec<u64>, lo: u32, bits: u32) {
    let n = items.len();
    let bits = bits.min(64);
    if n <= 1 || bits == 0 || lo >= 64 {
        return;
    }
    scratch.clear();
    scratch.resize(n, 0);
    let mut in_items = true;
    let mut done = 0;
    while done < bits && lo + done < 64 {
        let shift = lo + done;
        let width = (bits - done).min(DIGIT_BITS);
        done += width;
        let mask = (1u64 << width) - 1;
        let digit = |x: u64| ((x >> shift) & mask) as usize;
        let (src, dst): (&[u64], &mut [u64]) = if in_items {
            (&*items, &mut scratch[..])
        } else {
            (&scratch[..], &mut *items)
        };
        let mut at = [0usize; BUCKETS];
        for &x in src {
            at[digit(x)] += 1;
        }
        if at[digit(src[0])] == n {
            continue;
        }
        let mut sum = 0;
        for a in at.iter_mut() {
            let c = *a;
            *a = sum;
            sum += c;
        }
        for &x in src {
            let d = digit(x);
            dst[at[d]] = x;
            at[d] += 1;
        }
        in_items = !in_items;
    }
    if !in_items {
        items.copy_from_slice(scratch);
    }
}

/// Items staged per digit before they are written out together: one or two cache lines, so
/// the scatter writes whole lines instead of touching one line per item in every stream.
const STAGE: usize = 8;

/// Writes the items of `c` into the front of their digit's segment, in order, staging them in
/// small per-digit buffers (software write-combining).
fn scatter<T: Copy + Default>(c: &[T], segs: &mut [&mut [T]], digit: &impl Fn(&T) -> usize) {
    let mut stage = vec![[T::default(); STAGE]; segs.len()];
    let mut fill = vec![0u8; segs.len()];
    let flush = |seg: &mut &mut [T], items: &[T]| {
        let (head, tail) = std::mem::take(seg).split_at_mut(items.len());
        head.copy_from_slice(items);
        *seg = tail;
    };
    for &p in c {
        let d = digit(&p);
        let f = fill[d] as usize;
        stage[d][f] = p;
        if f + 1 == STAGE {
            flush(&mut segs[d], &stage[d]);
            fill[d] = 0;
        } else {
            fill[d] = (f + 1) as u8;
        }
    }
    for (d, seg) in segs.iter_mut().enumerate() {
        flush(seg, &stage[d][..fill[d] as usize]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sorts_stably_like_std() {
        let mut x: u64 = 0x9E3779B97F4A7C15;
        let mut pairs: Vec<(u64, u32)> = (0..100_000u32)
            .map(|i| {
                x ^= x << 13;
                x ^= x >> 7;
                x ^= x << 17;
                (x % 5000, i)
            })
            .collect();
        let mut expect = pairs.clone();
        expect.sort_by_key(|p| p.0); // stable
        radix_sort_pairs(&mut pairs, 13);
        assert_eq!(pairs, expect);
    }

    #[test]
    fn packed_keys_sort_on_their_bit_range_with_a_reused_scratch() {
        let mut x: u64 = 12345;
        let mut scratch = Vec::new();
        for bits in [1u32, 7, 11, 12, 22, 23, 32] {
            let mut v: Vec<u64> = (0..70_000u64)
                .map(|i| {
                    x = x
                        .wrapping_mul(6364136223846793005)
                        .wrapping_add(1442695040888963407);
                    (x >> 32) << 32 | i
                })
                .collect();
            let mask = if bits == 32 {
                u32::MAX as u64
            } else {
                (1u64 << bits) - 1
            };
            let mut expect = v.clone();
            expect.sort_by_key(|p| (p >> 32) & mask);
            radix_sort_u64(&mut v, &mut scratch, 32, bits);
            assert_eq!(v, expect, "{bits} bits");
        }
    }

    #[test]
    fn the_serial_sort_sorts_as_the_parallel_one() {
        let mut x: u64 = 7;
        let v: Vec<u64> = (0..20_000)
            .map(|_| {
                x ^= x << 13;
                x ^= x >> 7;
                x ^= x << 17;
                x
            })
            .collect();
        for (lo, bits) in [(32, 6), (32, 14), (0, 64), (40, 24), (60, 10), (3, 0)] {
            let mut a = v.clone();
            let mut b = v.clone();
            radix_sort_u64(&mut a, &mut Vec::new(), lo, bits);
            let mut scratch = vec![1, 2, 3];
            radix_sort_u64_serial(&mut b, &mut scratch, lo, bits);
            assert_eq!(a, b, "lo {lo} bits {bits}");
        }
    }

    #[test]
    fn bits_above_the_limit_are_ignored() {
        // Found by the ray_order fuzz target: 128 has bit 7 set, outside a 7-bit sort.
        let mut v = vec![(128u64, 0u32), (0, 1)];
        radix_sort_pairs(&mut v, 7);
        assert_eq!(v, vec![(128, 0), (0, 1)]);
    }

    #[test]
    fn degenerate_inputs() {
        let mut empty: Vec<(u64, u32)> = vec![];
        radix_sort_pairs(&mut empty, 32);
        let mut same = vec![(7u64, 3u32), (7, 1), (7, 2)];
        radix_sort_pairs(&mut same, 64);
        assert_eq!(same, vec![(7, 3), (7, 1), (7, 2)]);
        let mut wide = vec![(u64::MAX, 0u32), (0, 1), (1 << 63, 2)];
        radix_sort_pairs(&mut wide, 64);
        assert_eq!(wide, vec![(0, 1), (1 << 63, 2), (u64::MAX, 0)]);
    }
}

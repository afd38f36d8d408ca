//! Parallel, stable LSD radix sort of (key, value) pairs on the key's low `bits` bits.
//!
//! Each pass: every chunk of the input counts its digits (in parallel); a prefix sum over
//! (digit, chunk) gives each chunk a disjoint output segment per digit; the output slice is cut
//! into those segments with `split_at_mut`, so every chunk scatters into its own segments in
//! parallel without `unsafe`. Stability makes the result independent of the chunking.

use rayon::prelude::*;

const DIGIT_BITS: u32 = 8;
const BUCKETS: usize = 1 << DIGIT_BITS;
/// Below this many pairs per chunk, parallel chunks cost more than they save.
const MIN_CHUNK: usize = 1 << 14;

/// Sorts `pairs` by `key & ((1 << bits) - 1)`, stably. `bits` up to 64.
pub fn radix_sort_pairs(pairs: &mut Vec<(u64, u32)>, bits: u32) {
    radix_sort_by(pairs, 0, bits, |p| p.0);
}

/// Sorts `items` stably by the bits `[lo, lo + bits)` of `key(item)`.
///
/// Packing a 32-bit key and a 32-bit index into one `u64` and sorting on bits 32..64 moves
/// half the bytes of a `(u64, u32)` pair.
pub fn radix_sort_by<T, K>(items: &mut Vec<T>, lo: u32, bits: u32, key: K)
where
    T: Copy + Default + Send + Sync,
    K: Fn(&T) -> u64 + Sync,
{
    let pairs = items;
    let n = pairs.len();
    if n <= 1 || bits == 0 {
        return;
    }
    let passes = bits.min(64).div_ceil(DIGIT_BITS);
    let threads = rayon::current_num_threads().max(1);
    let chunk = n.div_ceil(threads * 2).max(MIN_CHUNK);
    let mut scratch: Vec<T> = vec![T::default(); n];
    let mut src = std::mem::take(pairs);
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
        let counts: Vec<[usize; BUCKETS]> = src
            .par_chunks(chunk)
            .map(|c| {
                let mut h = [0usize; BUCKETS];
                for t in c {
                    h[digit(t)] += 1;
                }
                h
            })
            .collect();
        if counts.iter().all(|h| h[digit(&src[0])] == src_len(h)) {
            // Every pair has the same digit in this pass: nothing moves.
            continue;
        }
        // Cut the destination into (digit-major, chunk-minor) segments.
        let mut segments: Vec<Vec<&mut [T]>> = (0..counts.len())
            .map(|_| Vec::with_capacity(BUCKETS))
            .collect();
        let mut rest: &mut [T] = &mut scratch;
        for d in 0..BUCKETS {
            for (c, h) in counts.iter().enumerate() {
                let (seg, tail) = std::mem::take(&mut rest).split_at_mut(h[d]);
                segments[c].push(seg);
                rest = tail;
            }
        }
        src.par_chunks(chunk)
            .zip(segments.par_iter_mut())
            .for_each(|(c, segs)| {
                let mut cursor = [0usize; BUCKETS];
                for &p in c {
                    let d = digit(&p);
                    segs[d][cursor[d]] = p;
                    cursor[d] += 1;
                }
            });
        std::mem::swap(&mut src, &mut scratch);
    }
    *pairs = src;
}

fn src_len(h: &[usize; BUCKETS]) -> usize {
    h.iter().sum()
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

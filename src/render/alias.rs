//! Walker's alias table (Vose's construction): picks one of `n` items with probability
//! proportional to its weight from one uniform number, in constant time, where inverting a
//! cumulative table searches `log2 n` entries of an array that may not be in cache. Next-event
//! estimation picks a light per path vertex; scenes with thousands of emitters (glTF emissive
//! meshes, light panels) would pay that search at every vertex.

/// One bucket: the item it keeps with probability `keep`, and the item it hands the rest to.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Bucket {
    keep: f32,
    alias: u32,
}

/// An alias table over non-negative weights.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct AliasTable {
    buckets: Vec<Bucket>,
    /// Each item's probability (its weight over the total).
    prob: Vec<f32>,
}

impl AliasTable {
    /// The table of `weights` (non-negative, finite) and their total. All zero (or a
    /// non-finite total): every item equally likely.
    pub fn new(weights: &[f64]) -> (AliasTable, f64) {
        let n = weights.len();
        let total: f64 = weights.iter().sum();
        let uniform = !(total > 0.0 && total.is_finite());
        let prob: Vec<f64> = weights
            .iter()
            .map(|&w| if uniform { 1.0 / n as f64 } else { w / total })
            .collect();
        // Scaled so the mean bucket holds exactly 1; small ones are topped up by large ones.
        let mut scaled: Vec<f64> = prob.iter().map(|&p| p * n as f64).collect();
        let mut buckets: Vec<Bucket> = (0..n)
            .map(|i| Bucket {
                keep: 1.0,
                alias: i as u32,
            })
            .collect();
        let (mut small, mut large): (Vec<usize>, Vec<usize>) =
            (0..n).partition(|&i| scaled[i] < 1.0);
        while let (Some(s), Some(&l)) = (small.pop(), large.last()) {
            buckets[s] = Bucket {
                keep: scaled[s] as f32,
                alias: l as u32,
            };
            scaled[l] -= 1.0 - scaled[s];
            if scaled[l] < 1.0 {
                large.pop();
                small.push(l);
            }
        }
        // What is left (rounding) keeps itself: `keep` 1, as initialised.
        let table = AliasTable {
            buckets,
            prob: prob.iter().map(|&p| p as f32).collect(),
        };
        (table, total)
    }

    /// Number of items.
    pub fn len(&self) -> usize {
        self.buckets.len()
    }

    /// True if there are no items.
    pub fn is_empty(&self) -> bool {
        self.buckets.is_empty()
    }

    /// The item `u` (uniform in [0, 1)) picks: its bucket from `u`'s leading part, then the
    /// bucket's item or its alias from the rest of `u`. `None` without items.
    #[inline]
    pub fn pick(&self, u: f32) -> Option<usize> {
        let n = self.buckets.len();
        let x = u.clamp(0.0, 1.0) * n as f32;
        let i = (x as usize).min(n.checked_sub(1)?);
        let b = self.buckets[i];
        Some(if x - (i as f32) < b.keep {
            i
        } else {
            b.alias as usize
        })
    }

    /// The probability with which [`AliasTable::pick`] returns item `i`.
    #[inline]
    pub fn prob(&self, i: usize) -> f32 {
        self.prob[i]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Evenly spaced `u` pick each item as often as its weight says: each bucket covers 1/n
    /// of [0, 1) and splits it exactly, so counts are within a few of the expected.
    #[test]
    fn picks_follow_the_weights() {
        let weights = [3.0, 0.0, 1.0, 10.0, 0.5, 0.5, 5.0];
        let (t, total) = AliasTable::new(&weights);
        assert_eq!(total, 20.0);
        let m = 1_000_000;
        let mut counts = vec![0usize; weights.len()];
        for k in 0..m {
            let u = (k as f32 + 0.5) / m as f32;
            counts[t.pick(u).expect("items")] += 1;
        }
        for (i, (&c, &w)) in counts.iter().zip(&weights).enumerate() {
            let want = w / total * m as f64;
            assert!(
                (c as f64 - want).abs() <= 2.0 + want * 1e-5,
                "{i}: {c} vs {want}"
            );
            assert!((t.prob(i) as f64 - w / total).abs() < 1e-7);
        }
        assert_eq!(counts[1], 0, "a zero weight is never picked");
    }

    #[test]
    fn zero_weights_are_uniform_and_no_items_pick_none() {
        let (t, total) = AliasTable::new(&[0.0, 0.0]);
        assert_eq!(total, 0.0);
        assert_eq!((t.pick(0.25), t.pick(0.75)), (Some(0), Some(1)));
        assert_eq!(t.prob(1), 0.5);
        let (empty, _) = AliasTable::new(&[]);
        assert!(empty.is_empty());
        assert_eq!(empty.pick(0.5), None);
        // The ends of [0, 1] stay in range.
        let (one, _) = AliasTable::new(&[2.0]);
        assert_eq!((one.pick(0.0), one.pick(1.0)), (Some(0), Some(0)));
    }
}

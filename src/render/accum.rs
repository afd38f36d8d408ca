//! What each path sample of a pass has gathered, kept in place, indexed by the sample.
//!
//! Rays are traced and shaded in cluster order, so the samples a shading task credits are
//! scattered over the pass. Every ray of a stream belongs to a different sample, so no two tasks
//! of a stage ever touch the same sample's cells; the cells are relaxed atomics only so that safe
//! code may write to scattered places from many threads. Relaxed loads and stores compile to
//! plain moves on x86-64 and ARM; the stages are separated by rayon joins, which order them.

use super::film::Layer;
use glam::Vec3;
use std::sync::atomic::{AtomicU32, Ordering::Relaxed};

/// One sample's light: the four layers, three cells each. The beauty is their sum.
#[repr(C, align(16))]
#[derive(Default)]
struct LightCells([AtomicU32; 12]);

/// One sample's first-hit AOVs: albedo (0..3), shading normal (3..6), distance (6).
#[derive(Default)]
struct AovCells([AtomicU32; 7]);

/// A sample's totals, read back once its path has ended.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Accum {
    /// Sum of the layers.
    pub beauty: Vec3,
    /// Per-layer sums, indexed by [`Layer`].
    pub layers: [Vec3; 4],
    /// First-hit albedo.
    pub albedo: Vec3,
    /// First-hit shading normal.
    pub normal: Vec3,
    /// First-hit distance (0 for a miss).
    pub depth: f32,
}

/// The accumulators of every sample of a pass.
#[derive(Default)]
pub struct PathAccum {
    light: Vec<LightCells>,
    aov: Vec<AovCells>,
}

#[inline]
fn add3(cells: &[AtomicU32], c: Vec3) {
    for (cell, v) in cells.iter().zip(c.to_array()) {
        let old = f32::from_bits(cell.load(Relaxed));
        cell.store((old + v).to_bits(), Relaxed);
    }
}

#[inline]
fn load3(cells: &[AtomicU32]) -> Vec3 {
    Vec3::new(
        f32::from_bits(cells[0].load(Relaxed)),
        f32::from_bits(cells[1].load(Relaxed)),
        f32::from_bits(cells[2].load(Relaxed)),
    )
}

#[inline]
fn store3(cells: &[AtomicU32], v: Vec3) {
    for (cell, x) in cells.iter().zip(v.to_array()) {
        cell.store(x.to_bits(), Relaxed);
    }
}

impl PathAccum {
    /// Makes room for `n` samples, all zero. Memory is kept between passes.
    pub fn reset(&mut self, n: usize) {
        // `take` zeroes what a pass used; only growth allocates.
        if self.light.len() < n {
            // Credited at random in cluster order: huge pages (`resize_parallel` asks for them).
            crate::memory::resize_parallel(&mut self.light, n, LightCells::default);
            crate::memory::resize_parallel(&mut self.aov, n, AovCells::default);
        }
    }

    /// Bytes per sample.
    pub const BYTES: usize = std::mem::size_of::<LightCells>() + std::mem::size_of::<AovCells>();

    /// Adds contribution `c` to sample `path`'s `layer`.
    #[inline]
    pub fn add(&self, path: u32, layer: Layer, c: Vec3) {
        let l = 3 * layer as usize;
        add3(&self.light[path as usize].0[l..l + 3], c);
    }

    /// Sets sample `path`'s first-hit AOVs.
    #[inline]
    pub fn set_aov(&self, path: u32, albedo: Vec3, normal: Vec3, depth: f32) {
        let cells = &self.aov[path as usize].0;
        store3(&cells[0..3], albedo);
        store3(&cells[3..6], normal);
        cells[6].store(depth.to_bits(), Relaxed);
    }

    /// Sample `path`'s totals; its cells are zeroed for the next pass.
    #[inline]
    pub fn take(&self, path: u32) -> Accum {
        let l = &self.light[path as usize].0;
        let a = &self.aov[path as usize].0;
        let layers = [
            load3(&l[0..3]),
            load3(&l[3..6]),
            load3(&l[6..9]),
            load3(&l[9..12]),
        ];
        let acc = Accum {
            beauty: layers[0] + layers[1] + layers[2] + layers[3],
            layers,
            albedo: load3(&a[0..3]),
            normal: load3(&a[3..6]),
            depth: f32::from_bits(a[6].load(Relaxed)),
        };
        l.iter().for_each(|c| c.store(0, Relaxed));
        a.iter().for_each(|c| c.store(0, Relaxed));
        acc
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn contributions_add_to_beauty_and_their_layer_and_take_clears() {
        let mut acc = PathAccum::default();
        acc.reset(3);
        acc.add(1, Layer::Indirect, Vec3::new(1.0, 2.0, 3.0));
        acc.add(1, Layer::Direct, Vec3::splat(0.5));
        acc.set_aov(1, Vec3::X, Vec3::Y, 2.5);
        let a = acc.take(1);
        assert_eq!(a.beauty, Vec3::new(1.5, 2.5, 3.5));
        assert_eq!(a.layers[Layer::Indirect as usize], Vec3::new(1.0, 2.0, 3.0));
        assert_eq!(a.layers[Layer::Direct as usize], Vec3::splat(0.5));
        assert_eq!(a.layers[Layer::Caustics as usize], Vec3::ZERO);
        assert_eq!((a.albedo, a.normal, a.depth), (Vec3::X, Vec3::Y, 2.5));
        assert_eq!(acc.take(1), Accum::default());
        assert_eq!(acc.take(0), Accum::default());
    }
}

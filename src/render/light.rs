//! Emissive triangles as area lights, sampled in proportion to power (area x max emission).

use crate::scene::Scene;
use glam::Vec3;

/// A point sampled on an emitter, seen from a shading point.
#[derive(Clone, Copy, Debug)]
pub struct LightSample {
    /// Point on the emitter.
    pub point: Vec3,
    /// Winding normal of the emitter (its emitting side).
    pub normal: Vec3,
    /// Emitted radiance towards the shading point (zero from the back side).
    pub radiance: Vec3,
    /// Probability density per unit *area* of having picked this point.
    pub pdf_area: f32,
}

/// The scene's emitters with a power CDF.
#[derive(Clone, Debug)]
pub struct Lights {
    tris: Vec<u32>,
    cdf: Vec<f32>,
    /// pdf of picking each emitter divided by its area (= pdf per unit area).
    pdf_area: Vec<f32>,
}

/// Winding normal (unnormalised, length = 2 x area) of triangle `t`.
#[inline]
pub fn winding_normal(scene: &Scene, t: usize) -> Vec3 {
    let [a, b, c] = scene.mesh.triangle(t);
    (b - a).cross(c - a)
}

impl Lights {
    /// Collects the emissive triangles of `scene`.
    pub fn new(scene: &Scene) -> Lights {
        let tris = scene.emissive_triangles();
        let power: Vec<f32> = tris
            .iter()
            .map(|&t| {
                let m = &scene.materials[scene.mesh.material_ids[t as usize] as usize];
                scene.mesh.triangle_area(t as usize) * m.emission.max_element()
            })
            .collect();
        let total: f64 = power.iter().map(|&p| p as f64).sum();
        let mut acc = 0.0f64;
        let cdf = power
            .iter()
            .map(|&p| {
                acc += p as f64;
                (acc / total) as f32
            })
            .collect();
        let pdf_area = tris
            .iter()
            .zip(&power)
            .map(|(&t, &p)| (p as f64 / total) as f32 / scene.mesh.triangle_area(t as usize))
            .collect();
        Lights {
            tris,
            cdf,
            pdf_area,
        }
    }

    /// True if the scene has no emitter.
    pub fn is_empty(&self) -> bool {
        self.tris.is_empty()
    }

    /// Number of emissive triangles.
    pub fn len(&self) -> usize {
        self.tris.len()
    }

    /// Area pdf with which [`Lights::sample`] would produce a point on triangle `t` (0 if `t`
    /// does not emit).
    pub fn pdf_area(&self, t: u32) -> f32 {
        match self.tris.binary_search(&t) {
            Ok(i) => self.pdf_area[i],
            Err(_) => 0.0,
        }
    }

    /// Samples a point on an emitter with three uniform numbers.
    pub fn sample(&self, scene: &Scene, u_pick: f32, u1: f32, u2: f32) -> Option<LightSample> {
        if self.tris.is_empty() {
            return None;
        }
        let i = self
            .cdf
            .partition_point(|&c| c <= u_pick)
            .min(self.tris.len() - 1);
        let t = self.tris[i] as usize;
        let [a, b, c] = scene.mesh.triangle(t);
        let su = u1.sqrt();
        let (ba, bb) = (1.0 - su, u2 * su);
        let point = a * ba + b * bb + c * (1.0 - ba - bb);
        let m = &scene.materials[scene.mesh.material_ids[t] as usize];
        Some(LightSample {
            point,
            normal: winding_normal(scene, t).normalize(),
            radiance: m.emission,
            pdf_area: self.pdf_area[i],
        })
    }
}

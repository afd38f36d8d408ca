//! One indexed mesh from the triangles' corners: a vertex is a distinct (position, texture
//! coordinate, normal) combination, numbered in order of position index, then texture
//! coordinate, then normal index (whatever the chunking or thread count). Corners without a
//! texture coordinate or normal (in a file where others have them) get (0, 0) / a zero normal,
//! which makes shading fall back to the geometric normal.

use super::faces::{Tris, NONE};
use crate::scene::Mesh;
use rayon::prelude::*;
use std::sync::atomic::{AtomicU64, Ordering::Relaxed};

/// The texture and normal indices of a corner as one sortable key (0 = both absent).
#[inline]
fn key(t: u32, n: u32) -> u64 {
    (u64::from(t.wrapping_add(1)) << 32) | u64::from(n.wrapping_add(1))
}

#[inline]
fn unkey(k: u64) -> (u32, u32) {
    (
        ((k >> 32) as u32).wrapping_sub(1),
        (k as u32).wrapping_sub(1),
    )
}

/// The corners of chunk `t`, as (position, key) per triangle corner.
#[inline]
fn corners(t: &Tris, i: usize) -> [(u32, u64); 3] {
    let v = t.v[i];
    let tt = t.t.get(i).copied().unwrap_or([NONE; 3]);
    let nn = t.n.get(i).copied().unwrap_or([NONE; 3]);
    [0, 1, 2].map(|k| (v[k], key(tt[k], nn[k])))
}

/// Builds the mesh of `tris` (in order) over the file's attribute arrays. `material_ids` are
/// copied as the chunks hold them.
pub(crate) fn index_mesh(
    tris: &[Tris],
    positions: &[[f32; 3]],
    uvs: &[[f32; 2]],
    normals: &[[f32; 3]],
) -> Mesh {
    let has_uv = tris.iter().any(|t| !t.t.is_empty());
    let has_n = tris.iter().any(|t| !t.n.is_empty());

    // Each position's smallest key among its corners (u64::MAX: unused).
    let slot: Vec<AtomicU64> = (0..positions.len())
        .into_par_iter()
        .map(|_| AtomicU64::new(u64::MAX))
        .collect();
    tris.par_iter().for_each(|t| {
        for i in 0..t.v.len() {
            for (v, k) in corners(t, i) {
                let s = &slot[v as usize];
                if s.load(Relaxed) > k {
                    s.fetch_min(k, Relaxed);
                }
            }
        }
    });
    // Other keys of a position, sorted and distinct.
    let mut extra: Vec<(u32, u64)> = if has_uv || has_n {
        tris.par_iter()
            .flat_map_iter(|t| {
                (0..t.v.len())
                    .flat_map(move |i| corners(t, i))
                    .filter(|&(v, k)| slot[v as usize].load(Relaxed) != k)
            })
            .collect()
    } else {
        Vec::new()
    };
    extra.par_sort_unstable();
    extra.dedup();

    // Number the vertices: each used position's first key, then its extra keys.
    let mut first = vec![u32::MAX; positions.len()];
    let mut extra_idx = vec![0u32; extra.len()];
    // Shading reads the mesh at random, hit by hit: huge pages (see `memory::huge_vec`).
    let vertices = positions.len() + extra.len();
    let mut out_pos = crate::memory::huge_vec(vertices);
    let mut out_uv = crate::memory::huge_vec(if has_uv { vertices } else { 0 });
    let mut out_n = crate::memory::huge_vec(if has_n { vertices } else { 0 });
    let mut push = |v: u32, k: u64| {
        let (t, n) = unkey(k);
        out_pos.push(positions[v as usize]);
        if has_uv {
            out_uv.push(if t == NONE { [0.0; 2] } else { uvs[t as usize] });
        }
        if has_n {
            out_n.push(if n == NONE {
                [0.0; 3]
            } else {
                normals[n as usize]
            });
        }
        out_pos.len() as u32 - 1
    };
    let mut e = 0usize;
    for (v, s) in slot.iter().enumerate() {
        let k = s.load(Relaxed);
        if k == u64::MAX {
            continue;
        }
        first[v] = push(v as u32, k);
        while e < extra.len() && extra[e].0 as usize == v {
            extra_idx[e] = push(v as u32, extra[e].1);
            e += 1;
        }
    }

    // Triangle indices and materials, chunk by chunk into their place.
    let total: usize = tris.iter().map(|t| t.v.len()).sum();
    let mut indices = crate::memory::huge_vec(total);
    indices.resize(total, [0u32; 3]);
    let mut material_ids = crate::memory::huge_vec(total);
    material_ids.resize(total, 0u32);
    let mut parts = Vec::with_capacity(tris.len());
    let (mut ri, mut rm) = (&mut indices[..], &mut material_ids[..]);
    for t in tris {
        let (a, b) = std::mem::take(&mut ri).split_at_mut(t.v.len());
        let (c, d) = std::mem::take(&mut rm).split_at_mut(t.v.len());
        parts.push((t, a, c));
        ri = b;
        rm = d;
    }
    parts.into_par_iter().for_each(|(t, idx, mat)| {
        for (i, out) in idx.iter_mut().enumerate() {
            *out = corners(t, i).map(|(v, k)| {
                if slot[v as usize].load(Relaxed) == k {
                    first[v as usize]
                } else {
                    // Present: every corner's key is its position's first or an extra.
                    let p = extra.partition_point(|&x| x < (v, k));
                    extra_idx[p.min(extra.len() - 1)]
                }
            });
        }
        mat.copy_from_slice(&t.mat);
    });
    Mesh {
        positions: out_pos,
        uvs: has_uv.then_some(out_uv),
        normals: has_n.then_some(out_n),
        indices,
        material_ids,
        // OBJ has no instancing.
        instancing: Default::default(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::obj::problems::Problems;

    fn tris(v: Vec<[u32; 3]>, t: Vec<[u32; 3]>, n: Vec<[u32; 3]>) -> Tris {
        let mat = vec![0; v.len()];
        Tris {
            v,
            t,
            n,
            mat,
            triangles: 0,
            degenerate: Vec::new(),
            huge_area: 0,
            strict: Problems::default(),
            notes: Problems::default(),
            over_budget: None,
        }
    }

    #[test]
    fn vertices_are_distinct_corner_combinations_in_position_order() {
        let pos: Vec<[f32; 3]> = (0..5).map(|i| [i as f32, 0.0, 0.0]).collect();
        let uv: Vec<[f32; 2]> = (0..3).map(|i| [i as f32, 1.0]).collect();
        // Position 3 is unused; position 1 has two uvs (0 and 2); position 2 none in one corner.
        let a = tris(vec![[4, 1, 2]], vec![[0, 2, 1]], vec![]);
        let b = tris(vec![[1, 0, 2]], vec![[0, 0, NONE]], vec![]);
        let m = index_mesh(&[a, b], &pos, &uv, &[]);
        assert!(m.normals.is_none());
        let uvs = m.uvs.as_ref().unwrap();
        let verts: Vec<([f32; 3], [f32; 2])> = m
            .positions
            .iter()
            .copied()
            .zip(uvs.iter().copied())
            .collect();
        // Sorted by (position, uv key): (0,uv0) (1,uv0) (1,uv2) (2,none) (2,uv1) (4,uv0)
        assert_eq!(
            verts,
            vec![
                ([0.0, 0.0, 0.0], [0.0, 1.0]),
                ([1.0, 0.0, 0.0], [0.0, 1.0]),
                ([1.0, 0.0, 0.0], [2.0, 1.0]),
                ([2.0, 0.0, 0.0], [0.0, 0.0]),
                ([2.0, 0.0, 0.0], [1.0, 1.0]),
                ([4.0, 0.0, 0.0], [0.0, 1.0]),
            ]
        );
        assert_eq!(m.indices, vec![[5, 2, 4], [1, 0, 3]]);
    }
}

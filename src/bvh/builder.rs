//! Parallel binned-SAH build of a binary tree; [`super::collapse`] makes it the wide [`Node`] tree.

use super::{Node, Tri};
use crate::scene::{Aabb, Mesh};
use glam::Vec3;

/// Most SAH bins per axis (the bin arrays' size; [`BuildParams::bins`] uses the first ones).
const BINS: usize = 32;
/// Largest leaf the build makes.
pub(crate) const MAX_LEAF: usize = 8;
/// SAH cost of one node traversal relative to one triangle test.
pub(crate) const C_TRAV: f32 = 2.0;
/// SAH cost of one triangle test.
pub(crate) const C_TRI: f32 = 1.0;
/// Cost of testing a leaf's pack of four triangles (one four-lane pass, like a node test),
/// used for the leaf-or-split decision.
pub(crate) const C_PACK: f32 = 2.0;
/// Below this depth splits are SAH; deeper ones are object-median splits, which bounds the
/// tree depth (and so the traversal stacks) for any input.
const SAH_DEPTH: u32 = 40;

/// How thoroughly the tree is built: SAH bins per axis, and the depth up to which splits are
/// SAH (deeper ones split at the object median, which costs less to find).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BuildParams {
    /// SAH bins per axis, 2 to 32.
    pub bins: usize,
    /// Depth below which splits are SAH (at most 40).
    pub sah_depth: u32,
}

impl BuildParams {
    /// The full build: 32 bins, SAH at every depth.
    pub const HIGH: BuildParams = BuildParams {
        bins: BINS,
        sah_depth: SAH_DEPTH,
    };
}

impl Default for BuildParams {
    fn default() -> Self {
        BuildParams::HIGH
    }
}
/// Nodes with more references than this recurse in parallel.
const PAR_RECURSE: usize = 4096;
/// Nodes with more references than this bin in parallel.
const PAR_BIN: usize = 65536;
/// Embree's limit on vertex coordinates: vertices beyond it (or non-finite) make a triangle
/// invalid, and Embree leaves such triangles out of its BVH; so do we.
const MAX_COORD: f32 = 1.844e18;

#[derive(Clone, Copy)]
pub(crate) struct PrimRef {
    pub bb: Aabb,
    pub idx: u32,
}

impl PrimRef {
    #[inline]
    fn centroid(&self) -> Vec3 {
        (self.bb.min + self.bb.max) * 0.5
    }
}

/// A node of the binary build tree; a subtree's references are one contiguous range.
pub(crate) enum BNode {
    /// References `start..start + count`.
    Leaf { bb: Aabb, start: u32, count: u32 },
    /// Two subtrees, the left one's references first.
    Inner { bb: Aabb, kids: Box<[BNode; 2]> },
}

#[derive(Clone, Copy)]
struct Bin {
    bb: Aabb,
    count: u32,
}

const EMPTY_BIN: Bin = Bin {
    bb: Aabb::EMPTY,
    count: 0,
};

type Bins = [[Bin; BINS]; 3];

/// Result of the build: the wide nodes, the reordered triangles and summary numbers.
pub(crate) struct Built {
    pub nodes: Vec<Node>,
    pub tris: Vec<Tri>,
    pub invalid: usize,
    pub max_depth: u32,
    pub leaves: usize,
}

fn valid_vertex(p: [f32; 3]) -> bool {
    p.iter().all(|c| c.is_finite() && c.abs() <= MAX_COORD)
}

/// Builds the tree over the valid triangles of `mesh` in `range` (leaves name them by their
/// index in the whole mesh).
pub(crate) fn build(mesh: &Mesh, range: std::ops::Range<usize>, params: BuildParams) -> Built {
    let params = BuildParams {
        bins: params.bins.clamp(2, BINS),
        sah_depth: params.sah_depth.min(SAH_DEPTH),
    };
    use rayon::prelude::*;
    let vertex = |i: u32| mesh.positions.get(i as usize).copied();
    let first = range.start;
    let refs_opt: Vec<Option<PrimRef>> = mesh.indices[range]
        .par_iter()
        .enumerate()
        .map(|(t, tri)| {
            let t = first + t;
            let (a, b, c) = (vertex(tri[0])?, vertex(tri[1])?, vertex(tri[2])?);
            if !(valid_vertex(a) && valid_vertex(b) && valid_vertex(c)) {
                return None;
            }
            let mut bb = Aabb::EMPTY;
            bb.grow(Vec3::from(a));
            bb.grow(Vec3::from(b));
            bb.grow(Vec3::from(c));
            Some(PrimRef { bb, idx: t as u32 })
        })
        .collect();
    let invalid = refs_opt.iter().filter(|r| r.is_none()).count();
    let mut refs: Vec<PrimRef> = refs_opt.into_iter().flatten().collect();
    let root_bb = refs
        .par_iter()
        .fold(|| Aabb::EMPTY, |a, r| a.union(&r.bb))
        .reduce(|| Aabb::EMPTY, |a, b| a.union(&b));

    let (root, max_depth) = if refs.is_empty() {
        (None, 0)
    } else {
        let (n, d) = build_rec(&mut refs, 0, root_bb, 0, &params);
        (Some(n), d)
    };

    let (nodes, tris, leaves) = super::collapse::collapse(root.as_ref(), &refs, mesh);
    Built {
        nodes,
        tris,
        invalid,
        max_depth,
        leaves,
    }
}

fn centroid_bounds(refs: &[PrimRef]) -> Aabb {
    use rayon::prelude::*;
    let f = |mut a: Aabb, r: &PrimRef| {
        a.grow(r.centroid());
        a
    };
    if refs.len() > PAR_BIN {
        refs.par_chunks(8192)
            .map(|c| c.iter().fold(Aabb::EMPTY, f))
            .reduce(|| Aabb::EMPTY, |a, b| a.union(&b))
    } else {
        refs.iter().fold(Aabb::EMPTY, f)
    }
}

#[inline]
fn bin_of(c: f32, min: f32, scale: f32, bins: usize) -> usize {
    // `as usize` saturates (NaN to 0), so this never leaves 0..bins.
    (((c - min) * scale) as usize).min(bins - 1)
}

fn bin_refs(refs: &[PrimRef], cmin: Vec3, scale: Vec3, nb: usize) -> Bins {
    let mut bins = [[EMPTY_BIN; BINS]; 3];
    for r in refs {
        let c = r.centroid();
        for a in 0..3 {
            let b = &mut bins[a][bin_of(c[a], cmin[a], scale[a], nb)];
            b.bb = b.bb.union(&r.bb);
            b.count += 1;
        }
    }
    bins
}

fn merge_bins(mut a: Bins, b: Bins) -> Bins {
    for (xa, xb) in a.iter_mut().zip(b.iter()) {
        for (p, q) in xa.iter_mut().zip(xb.iter()) {
            p.bb = p.bb.union(&q.bb);
            p.count += q.count;
        }
    }
    a
}

fn make_leaf(bb: Aabb, offset: u32, n: usize) -> BNode {
    BNode::Leaf {
        bb,
        start: offset,
        count: n as u32,
    }
}

fn bounds_of(refs: &[PrimRef]) -> Aabb {
    refs.iter().fold(Aabb::EMPTY, |a, r| a.union(&r.bb))
}

/// Recursive build of `refs` (whose union of boxes is `bb`), placed at `offset` of the final
/// reference array. Returns the node and the depth of its deepest leaf.
fn build_rec(
    refs: &mut [PrimRef],
    offset: u32,
    bb: Aabb,
    depth: u32,
    params: &BuildParams,
) -> (BNode, u32) {
    let n = refs.len();
    if n <= 1 {
        return (make_leaf(bb, offset, n), depth);
    }
    let cb = centroid_bounds(refs);
    let ext = cb.extent();
    let mid = if depth < params.sah_depth && ext.max_element() > 0.0 {
        sah_split(refs, bb, cb, params.bins)
    } else {
        None
    };
    let mid = match mid {
        Some(SahChoice::Leaf) => return (make_leaf(bb, offset, n), depth),
        Some(SahChoice::Split(m)) => m,
        None => {
            if n <= MAX_LEAF {
                return (make_leaf(bb, offset, n), depth);
            }
            median_split(refs, ext)
        }
    };
    let (l, r) = refs.split_at_mut(mid);
    let lbb = bounds_of_fast(l);
    let rbb = bounds_of_fast(r);
    let roff = offset + mid as u32;
    let ((ln, ld), (rn, rd)) = if n > PAR_RECURSE {
        rayon::join(
            || build_rec(l, offset, lbb, depth + 1, params),
            || build_rec(r, roff, rbb, depth + 1, params),
        )
    } else {
        (
            build_rec(l, offset, lbb, depth + 1, params),
            build_rec(r, roff, rbb, depth + 1, params),
        )
    };
    (
        BNode::Inner {
            bb,
            kids: Box::new([ln, rn]),
        },
        ld.max(rd),
    )
}

fn bounds_of_fast(refs: &[PrimRef]) -> Aabb {
    use rayon::prelude::*;
    if refs.len() > PAR_BIN {
        refs.par_chunks(8192)
            .map(bounds_of)
            .reduce(|| Aabb::EMPTY, |a, b| a.union(&b))
    } else {
        bounds_of(refs)
    }
}

enum SahChoice {
    Leaf,
    Split(usize),
}

/// Splits at the median along the axis of largest centroid extent (any split if all
/// centroids coincide). Returns the split index (0 < mid < n).
fn median_split(refs: &mut [PrimRef], ext: Vec3) -> usize {
    let mid = refs.len() / 2;
    let axis = if ext.x >= ext.y && ext.x >= ext.z {
        0
    } else if ext.y >= ext.z {
        1
    } else {
        2
    };
    if ext[axis] > 0.0 {
        refs.select_nth_unstable_by(mid, |a, b| {
            a.centroid()[axis].total_cmp(&b.centroid()[axis])
        });
    }
    mid
}

fn sah_split(refs: &mut [PrimRef], bb: Aabb, cb: Aabb, nb: usize) -> Option<SahChoice> {
    use rayon::prelude::*;
    let n = refs.len();
    let ext = cb.extent();
    let k = nb as f32 * (1.0 - 1e-6);
    let scale = Vec3::new(
        if ext.x > 0.0 { k / ext.x } else { 0.0 },
        if ext.y > 0.0 { k / ext.y } else { 0.0 },
        if ext.z > 0.0 { k / ext.z } else { 0.0 },
    );
    let cmin = cb.min;
    let bins = if n > PAR_BIN {
        refs.par_chunks(8192)
            .map(|c| bin_refs(c, cmin, scale, nb))
            .reduce(|| [[EMPTY_BIN; BINS]; 3], merge_bins)
    } else {
        bin_refs(refs, cmin, scale, nb)
    };
    let mut best = (f32::INFINITY, 0usize, 0usize); // cost, axis, last bin of the left side
    for (a, axis_bins) in bins.iter().enumerate() {
        if scale[a] == 0.0 {
            continue;
        }
        let mut right_area = [0f32; BINS];
        let mut right_cnt = [0u32; BINS];
        let mut acc = Aabb::EMPTY;
        let mut cnt = 0;
        for i in (1..nb).rev() {
            acc = acc.union(&axis_bins[i].bb);
            cnt += axis_bins[i].count;
            right_area[i] = acc.surface_area();
            right_cnt[i] = cnt;
        }
        let mut lacc = Aabb::EMPTY;
        let mut lcnt = 0;
        for i in 0..nb - 1 {
            lacc = lacc.union(&axis_bins[i].bb);
            lcnt += axis_bins[i].count;
            let rc = right_cnt[i + 1];
            if lcnt == 0 || rc == 0 {
                continue;
            }
            let cost = lacc.surface_area() * lcnt as f32 + right_area[i + 1] * rc as f32;
            if cost < best.0 {
                best = (cost, a, i);
            }
        }
    }
    if !best.0.is_finite() {
        return None;
    }
    let area = bb.surface_area();
    // Leaves are tested four triangles at a time: a leaf costs per pack of four.
    let leaf_cost = C_PACK * n.div_ceil(4) as f32;
    let split_cost = if area > 0.0 {
        C_TRAV + C_TRI * best.0 / area
    } else {
        C_TRAV + C_TRI * n as f32
    };
    if n <= MAX_LEAF && leaf_cost <= split_cost {
        return Some(SahChoice::Leaf);
    }
    let (axis, last) = (best.1, best.2);
    let (m, s) = (cmin[axis], scale[axis]);
    let mid = partition(refs, |r| bin_of(r.centroid()[axis], m, s, nb) <= last);
    if mid == 0 || mid == n {
        return None;
    }
    Some(SahChoice::Split(mid))
}

/// In-place partition: elements satisfying `pred` first. Returns their count.
fn partition(refs: &mut [PrimRef], pred: impl Fn(&PrimRef) -> bool) -> usize {
    let mut i = 0;
    let mut j = refs.len();
    loop {
        while i < j && pred(&refs[i]) {
            i += 1;
        }
        while i < j && !pred(&refs[j - 1]) {
            j -= 1;
        }
        if i >= j {
            return i;
        }
        refs.swap(i, j - 1);
        i += 1;
        j -= 1;
    }
}

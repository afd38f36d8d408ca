//! The binary build tree collapsed into [`ARITY`]-wide nodes, SAH-optimally (Ylitie, Karras
//! and Laine 2017, "Efficient Incoherent Ray Traversal on GPUs Through Compressed Wide BVHs"):
//! a bottom-up pass finds for every binary subtree the cheapest way to stand as at most `i`
//! child slots of a wide node (one leaf over all its triangles, one wide node, or its two
//! subtrees' slots side by side), and a top-down pass emits that choice. A greedy collapse
//! (open the largest child until the node is full) leaves the nodes above the leaves with as
//! many children as their subtree has binary leaves; this one merges small subtrees into one
//! leaf and fills the slots where the SAH says so.

use super::builder::{BNode, PrimRef, C_PACK, C_TRAV, MAX_LEAF};
use super::{Node, Tri, ARITY, EMPTY_CHILD, LEAF_BIT};
use crate::scene::{Aabb, Mesh};

/// How one binary subtree is represented, for every number of slots it may take.
struct Plan {
    bb: Aabb,
    /// Its references: `start..start + count` of the build's reference array.
    start: u32,
    count: u32,
    /// `left[i - 1]` for `i >= 2`: slots the left subtree gets when the subtree is opened
    /// into `i` slots; 0 when it is cheaper as one slot.
    left: [u8; ARITY],
    /// As one slot: one leaf (else one wide node).
    as_leaf: bool,
    /// As a wide node: the slots of its left subtree (the right one gets the rest).
    node_left: u8,
    kids: Option<Box<[Plan; 2]>>,
}

/// Levels of the binary tree whose two subtrees are planned in parallel.
const PAR_DEPTH: u32 = 12;

/// `cost[i - 1]`: SAH cost of a subtree as at most `i` slots (only the bottom-up pass keeps
/// it, not the plan).
type Costs = [f32; ARITY];

/// The plan of `node`'s subtree, `depth` levels below the root (the subtrees of the top
/// levels planned in parallel), and its costs.
fn plan(node: &BNode, depth: u32) -> (Plan, Costs) {
    match node {
        BNode::Leaf { bb, start, count } => {
            let plan = Plan {
                bb: *bb,
                start: *start,
                count: *count,
                left: [0; ARITY],
                as_leaf: true,
                node_left: 0,
                kids: None,
            };
            (plan, [leaf_cost(bb, *count); ARITY])
        }
        BNode::Inner { bb, kids } => {
            let [l, r] = &**kids;
            let ((pl, cl), (pr, cr)) = if depth < PAR_DEPTH {
                rayon::join(|| plan(l, depth + 1), || plan(r, depth + 1))
            } else {
                (plan(l, depth + 1), plan(r, depth + 1))
            };
            // split[j - 1]: the cheapest split of `j` slots between the two subtrees.
            let mut split = [(f32::INFINITY, 0u8); ARITY];
            for (j, sp) in split.iter_mut().enumerate().skip(1) {
                for k in 1..=j {
                    let c = cl[k - 1] + cr[j - k];
                    if c < sp.0 {
                        *sp = (c, k as u8);
                    }
                }
            }
            let count = pl.count + pr.count;
            let (open, node_left) = split[ARITY - 1];
            let as_node = bb.surface_area() * C_TRAV + open;
            let leaf = if count as usize <= MAX_LEAF {
                leaf_cost(bb, count)
            } else {
                f32::INFINITY
            };
            let as_leaf = leaf <= as_node;
            let one = leaf.min(as_node);
            let mut cost = [one; ARITY];
            let mut left = [0; ARITY];
            for i in 1..ARITY {
                if split[i].0 < one {
                    cost[i] = split[i].0;
                    left[i] = split[i].1;
                }
            }
            let plan = Plan {
                bb: *bb,
                start: pl.start,
                count,
                left,
                as_leaf,
                node_left,
                kids: Some(Box::new([pl, pr])),
            };
            (plan, cost)
        }
    }
}

/// SAH cost of one leaf over `count` triangles: leaves are tested four triangles at a time.
fn leaf_cost(bb: &Aabb, count: u32) -> f32 {
    if count == 0 {
        0.0
    } else {
        bb.surface_area() * C_PACK * count.div_ceil(4) as f32
    }
}

/// Appends to `slots` the slots of `p` taken as at most `i` slots.
fn slots<'p>(p: &'p Plan, i: usize, slots_out: &mut Vec<&'p Plan>) {
    let k = p.left.get(i.wrapping_sub(1)).copied().unwrap_or(0) as usize;
    match &p.kids {
        Some(kids) if i >= 2 && k > 0 => {
            slots(&kids[0], k, slots_out);
            slots(&kids[1], i - k, slots_out);
        }
        _ => slots_out.push(p),
    }
}

/// Output of the collapse: wide nodes in pre-order and the leaf triangles in leaf order, each
/// leaf starting at a multiple of four.
struct Out<'a> {
    nodes: Vec<Node>,
    tris: Vec<Tri>,
    leaves: usize,
    refs: &'a [PrimRef],
    mesh: &'a Mesh,
}

/// Never-hit padding between leaves.
const PAD: Tri = Tri {
    v0: [f32::NAN; 3],
    v1: [f32::NAN; 3],
    v2: [f32::NAN; 3],
    prim: u32::MAX,
};

impl Out<'_> {
    /// A leaf over the references of `p`: its child-slot encoding and triangle count.
    fn leaf(&mut self, p: &Plan) -> (u32, u32) {
        self.leaves += 1;
        if p.count == 0 {
            return (EMPTY_CHILD, 0);
        }
        let first = self.tris.len();
        let (s, n) = (p.start as usize, p.count as usize);
        for r in self.refs.get(s..s + n).unwrap_or(&[]) {
            let [a, b, c] = self.mesh.indices[r.idx as usize];
            self.tris.push(Tri {
                v0: self.mesh.positions[a as usize],
                v1: self.mesh.positions[b as usize],
                v2: self.mesh.positions[c as usize],
                prim: r.idx,
            });
        }
        while !self.tris.len().is_multiple_of(4) {
            self.tris.push(PAD);
        }
        (LEAF_BIT | first as u32, p.count)
    }

    /// A wide node for the inner subtree `p` (pre-order: the node before its children).
    fn node(&mut self, p: &Plan) -> (u32, u32) {
        let mut s = Vec::with_capacity(ARITY);
        if let Some(kids) = &p.kids {
            let k = p.node_left as usize;
            slots(&kids[0], k, &mut s);
            slots(&kids[1], ARITY - k, &mut s);
        }
        let idx = self.nodes.len();
        self.nodes.push(Node::EMPTY);
        for (i, c) in s.iter().enumerate() {
            let (enc, cnt) = self.slot(c);
            if let Some(n) = self.nodes.get_mut(idx) {
                n.set(i, &c.bb, enc, cnt);
            }
        }
        (idx as u32, 0)
    }

    /// The subtree `p` as one slot, as its plan says.
    fn slot(&mut self, p: &Plan) -> (u32, u32) {
        if p.as_leaf || p.kids.is_none() {
            self.leaf(p)
        } else {
            self.node(p)
        }
    }
}

/// The wide tree of the binary tree `root` over `refs` (root at index 0, always a node):
/// nodes, reordered triangles (leaves padded to packs of four), leaves.
pub(crate) fn collapse(
    root: Option<&BNode>,
    refs: &[PrimRef],
    mesh: &Mesh,
) -> (Vec<Node>, Vec<Tri>, usize) {
    let mut out = Out {
        nodes: Vec::with_capacity(refs.len() / 4 + 1),
        tris: Vec::with_capacity(refs.len() + refs.len() / 2),
        leaves: 0,
        refs,
        mesh,
    };
    match root.map(|r| plan(r, 0).0) {
        None => out.nodes.push(Node::EMPTY),
        Some(p) if p.kids.is_none() => {
            out.nodes.push(Node::EMPTY);
            let (enc, cnt) = out.leaf(&p);
            out.nodes[0].set(0, &p.bb, enc, cnt);
        }
        Some(p) => {
            out.node(&p);
        }
    }
    (out.nodes, out.tris, out.leaves)
}

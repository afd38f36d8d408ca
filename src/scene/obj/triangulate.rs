//! Polygon triangulation: convex polygons are fanned from their first corner (as every OBJ
//! reader does), concave ones ear-clipped in the plane of their Newell normal.

/// Polygons with more vertices than this that are not convex are fanned (with a warning)
/// instead of ear-clipped, to keep loading time bounded (ear clipping is quadratic).
const MAX_EAR_CLIP: usize = 512;

/// How a polygon with more than three vertices is to be triangulated.
#[derive(Debug, PartialEq)]
pub(crate) enum Triangulation {
    /// Convex (or degenerate): a fan from the first vertex is correct.
    Fan,
    /// Triangles as polygon-corner indices, in the polygon's winding.
    Triangles(Vec<[usize; 3]>),
    /// Self-intersecting or too large to ear-clip: fanned, with a warning.
    FanFallback(&'static str),
}

/// Triangulates a planar (or nearly planar) polygon: convex ones are fanned, concave ones
/// ear-clipped in the plane of their Newell normal.
pub(crate) fn triangulate(pts: &[[f32; 3]]) -> Triangulation {
    let n = pts.len();
    if n <= 3 {
        return Triangulation::Fan;
    }
    let p: Vec<[f64; 3]> = pts.iter().map(|q| q.map(f64::from)).collect();
    // Newell normal.
    let mut nrm = [0.0f64; 3];
    for i in 0..n {
        let (a, b) = (p[i], p[(i + 1) % n]);
        nrm[0] += (a[1] - b[1]) * (a[2] + b[2]);
        nrm[1] += (a[2] - b[2]) * (a[0] + b[0]);
        nrm[2] += (a[0] - b[0]) * (a[1] + b[1]);
    }
    let ax = (0..3)
        .max_by(|&i, &j| nrm[i].abs().total_cmp(&nrm[j].abs()))
        .unwrap_or(2);
    // Twice the largest fan triangle's area, to tell a degenerate polygon (all zero) from
    // one whose parts cancel out (a bow tie).
    let mut fan_max = 0.0f64;
    for i in 1..n - 1 {
        let (a, b, c) = (p[0], p[i], p[i + 1]);
        let e1 = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
        let e2 = [c[0] - a[0], c[1] - a[1], c[2] - a[2]];
        let cr = [
            e1[1] * e2[2] - e1[2] * e2[1],
            e1[2] * e2[0] - e1[0] * e2[2],
            e1[0] * e2[1] - e1[1] * e2[0],
        ];
        fan_max = fan_max.max((cr[0] * cr[0] + cr[1] * cr[1] + cr[2] * cr[2]).sqrt());
    }
    if !nrm[ax].is_finite() || nrm[ax].abs() <= 1e-9 * fan_max || fan_max == 0.0 {
        return if fan_max == 0.0 || !nrm[ax].is_finite() {
            Triangulation::Fan // degenerate: its triangles have zero area anyway
        } else {
            Triangulation::FanFallback("self-intersecting polygon")
        };
    }
    let (u, v) = ((ax + 1) % 3, (ax + 2) % 3);
    // 2D coordinates, oriented so the polygon is counter-clockwise.
    let flip = nrm[ax] < 0.0;
    let q: Vec<[f64; 2]> = p
        .iter()
        .map(|c| if flip { [c[v], c[u]] } else { [c[u], c[v]] })
        .collect();
    let cross = |a: [f64; 2], b: [f64; 2], c: [f64; 2]| {
        (b[0] - a[0]) * (c[1] - b[1]) - (b[1] - a[1]) * (c[0] - b[0])
    };
    let mut ext = 0.0f64;
    for c in &q {
        ext = ext.max(c[0].abs()).max(c[1].abs());
    }
    let eps = 1e-12 * ext * ext;
    // Convex: no right turn and total turning of one full circle (rules out pentagrams).
    let mut turning = 0.0f64;
    let mut convex = true;
    for i in 0..n {
        let (a, b, c) = (q[(i + n - 1) % n], q[i], q[(i + 1) % n]);
        if cross(a, b, c) < -eps {
            convex = false;
            break;
        }
        let d1 = [b[0] - a[0], b[1] - a[1]];
        let d2 = [c[0] - b[0], c[1] - b[1]];
        turning += (d1[0] * d2[1] - d1[1] * d2[0]).atan2(d1[0] * d2[0] + d1[1] * d2[1]);
    }
    if convex && (turning - std::f64::consts::TAU).abs() < 1e-3 {
        return Triangulation::Fan;
    }
    if n > MAX_EAR_CLIP {
        return Triangulation::FanFallback("concave polygon too large to ear-clip");
    }
    let inside = |t: [[f64; 2]; 3], x: [f64; 2]| {
        let d0 = cross(t[0], t[1], x);
        let d1 = cross(t[1], t[2], x);
        let d2 = cross(t[2], t[0], x);
        d0 >= -eps && d1 >= -eps && d2 >= -eps
    };
    let mut rem: Vec<usize> = (0..n).collect();
    let mut tris = Vec::with_capacity(n - 2);
    let mut i = 0usize;
    let mut misses = 0usize;
    while rem.len() > 3 {
        let m = rem.len();
        i %= m;
        let (ia, ib, ic) = (rem[(i + m - 1) % m], rem[i], rem[(i + 1) % m]);
        let t = [q[ia], q[ib], q[ic]];
        let is_ear = cross(t[0], t[1], t[2]) > eps
            && rem.iter().all(|&k| {
                k == ia
                    || k == ib
                    || k == ic
                    || q[k] == t[0]
                    || q[k] == t[1]
                    || q[k] == t[2]
                    || !inside(t, q[k])
            });
        if is_ear {
            tris.push([ia, ib, ic]);
            rem.remove(i);
            misses = 0;
            continue;
        }
        i += 1;
        misses += 1;
        if misses > m {
            // No ear: drop a vertex on a straight line (zero-area corner) if there is one,
            // else the polygon intersects itself.
            let flat = (0..m).find(|&j| {
                let (a, b, c) = (rem[(j + m - 1) % m], rem[j], rem[(j + 1) % m]);
                cross(q[a], q[b], q[c]).abs() <= eps
            });
            match flat {
                Some(j) => {
                    rem.remove(j);
                    misses = 0;
                }
                None => return Triangulation::FanFallback("self-intersecting polygon"),
            }
        }
    }
    tris.push([rem[0], rem[1], rem[2]]);
    Triangulation::Triangles(tris)
}

/// The fan from the first corner: `(0, i, i + 1)`.
pub(crate) fn fan(n: usize) -> impl Iterator<Item = [usize; 3]> {
    (1..n.saturating_sub(1)).map(|i| [0, i, i + 1])
}

#[cfg(test)]
mod tests {
    use super::*;

    fn area2(t: [[f64; 2]; 3]) -> f64 {
        (t[1][0] - t[0][0]) * (t[2][1] - t[0][1]) - (t[1][1] - t[0][1]) * (t[2][0] - t[0][0])
    }

    /// Random simple star-shaped polygons (concave in general), in a tilted plane: the ear
    /// clipping covers exactly the polygon's area with triangles of the polygon's winding.
    #[test]
    fn ear_clipping_covers_random_star_polygons() {
        let mut x: u64 = 88172645463325252;
        let mut rnd = || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x >> 11) as f64 / (1u64 << 53) as f64
        };
        for _ in 0..300 {
            let n = 4 + (rnd() * 30.0) as usize;
            let pts2: Vec<[f64; 2]> = (0..n)
                .map(|i| {
                    let a = std::f64::consts::TAU * (i as f64 + 0.3 * rnd()) / n as f64;
                    let r = 0.2 + rnd();
                    [r * a.cos(), r * a.sin()]
                })
                .collect();
            let poly_area: f64 = (0..n)
                .map(|i| {
                    let (a, b) = (pts2[i], pts2[(i + 1) % n]);
                    a[0] * b[1] - b[0] * a[1]
                })
                .sum::<f64>()
                / 2.0;
            // Embed in the plane z = 0.3 x + 0.2 y (dominant axis z).
            let pts: Vec<[f32; 3]> = pts2
                .iter()
                .map(|p| [p[0] as f32, p[1] as f32, (0.3 * p[0] + 0.2 * p[1]) as f32])
                .collect();
            let tris = match triangulate(&pts) {
                Triangulation::Fan => (1..n - 1).map(|i| [0, i, i + 1]).collect(),
                Triangulation::Triangles(t) => t,
                Triangulation::FanFallback(w) => panic!("fallback: {w}"),
            };
            assert_eq!(tris.len(), n - 2);
            let q: Vec<[f64; 2]> = pts.iter().map(|p| [p[0] as f64, p[1] as f64]).collect();
            let mut sum = 0.0;
            for t in &tris {
                let a = area2([q[t[0]], q[t[1]], q[t[2]]]);
                assert!(a >= -1e-6, "flipped triangle {t:?} in {q:?}");
                sum += a / 2.0;
            }
            assert!((sum - poly_area).abs() < 1e-4, "area {sum} vs {poly_area}");
        }
    }

    #[test]
    fn convex_polygons_are_left_to_the_fan() {
        let sq = [
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [1.0, 1.0, 0.0],
            [0.0, 1.0, 0.0],
        ];
        assert_eq!(triangulate(&sq), Triangulation::Fan);
        // clockwise too
        let cw: Vec<[f32; 3]> = sq.iter().rev().copied().collect();
        assert_eq!(triangulate(&cw), Triangulation::Fan);
        // a pentagram has only left turns but winds twice: not convex
        let star: Vec<[f32; 3]> = (0..5)
            .map(|i| {
                let a = std::f32::consts::TAU * (2 * i) as f32 / 5.0;
                [a.cos(), a.sin(), 0.0]
            })
            .collect();
        assert_ne!(triangulate(&star), Triangulation::Fan);
    }
}

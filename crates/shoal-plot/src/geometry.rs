//! Hull outlines for drawing: the edges of the convex hull of the leaders' positions in 3-D, and
//! the polygon of their top-view (x–y) projection. Degenerate sets (coplanar, collinear, fewer
//! than four points, repeated points) give the outline of their lower-dimensional hull.

use shoal_core::Vec3;

/// Edges (index pairs) of the convex hull of `pts` (3-D). Brute force over triples, O(M⁴): meant
/// for leader sets (M ≲ 30).
pub fn hull_edges_3d(pts: &[Vec3]) -> Vec<(usize, usize)> {
    let n = pts.len();
    let scale = pts
        .iter()
        .flat_map(|p| pts.iter().map(move |q| (p - q).norm()))
        .fold(0.0, f64::max);
    if n < 2 || scale == 0.0 {
        return Vec::new();
    }
    let tol = 1e-9 * scale;
    let mut edges = Vec::new();
    let mut push = |a: usize, b: usize| {
        let e = (a.min(b), a.max(b));
        if a != b && !edges.contains(&e) {
            edges.push(e);
        }
    };
    let mut found_facet = false;
    for i in 0..n {
        for j in i + 1..n {
            for k in j + 1..n {
                let normal = (pts[j] - pts[i]).cross(&(pts[k] - pts[i]));
                let len = normal.norm();
                if len <= tol * scale {
                    continue; // collinear triple
                }
                let u = normal / len;
                let side = |p: &Vec3| u.dot(&(p - pts[i]));
                let (mut pos, mut neg) = (false, false);
                for p in pts {
                    let s = side(p);
                    pos |= s > tol;
                    neg |= s < -tol;
                }
                if pos && neg {
                    continue;
                }
                if !pos && !neg {
                    // every point on this plane: the set is coplanar
                    return planar_outline(pts, &u);
                }
                found_facet = true;
                // the facet may hold more than three points: outline it in its plane
                let on: Vec<usize> = (0..n).filter(|&m| side(&pts[m]).abs() <= tol).collect();
                let facet: Vec<Vec3> = on.iter().map(|&m| pts[m]).collect();
                for (a, b) in planar_outline(&facet, &u) {
                    push(on[a], on[b]);
                }
            }
        }
    }
    if !found_facet {
        // collinear: the two extreme points
        let dir = (0..n)
            .map(|m| pts[m] - pts[0])
            .max_by(|a, b| a.norm().total_cmp(&b.norm()))
            .unwrap_or_else(Vec3::zeros);
        let proj = |m: usize| dir.dot(&(pts[m] - pts[0]));
        let lo = (0..n)
            .min_by(|&a, &b| proj(a).total_cmp(&proj(b)))
            .unwrap_or(0);
        let hi = (0..n)
            .max_by(|&a, &b| proj(a).total_cmp(&proj(b)))
            .unwrap_or(0);
        push(lo, hi);
    }
    edges
}

/// Outline edges of coplanar points with unit normal `u`.
fn planar_outline(pts: &[Vec3], u: &Vec3) -> Vec<(usize, usize)> {
    // an orthonormal basis of the plane
    let a = if u.x.abs() < 0.9 {
        Vec3::x()
    } else {
        Vec3::y()
    };
    let e1 = u.cross(&a).normalize();
    let e2 = u.cross(&e1);
    let flat: Vec<(f64, f64)> = pts.iter().map(|p| (e1.dot(p), e2.dot(p))).collect();
    let poly = convex_hull_2d(&flat);
    match poly.len() {
        0 | 1 => Vec::new(),
        2 => vec![(poly[0], poly[1])],
        m => (0..m).map(|i| (poly[i], poly[(i + 1) % m])).collect(),
    }
}

/// Indices of the convex hull of 2-D points, counter-clockwise (Andrew's monotone chain).
/// Collinear input gives its two extreme points; a single point gives itself.
pub fn convex_hull_2d(pts: &[(f64, f64)]) -> Vec<usize> {
    let mut idx: Vec<usize> = (0..pts.len()).collect();
    idx.sort_by(|&a, &b| {
        pts[a]
            .0
            .total_cmp(&pts[b].0)
            .then(pts[a].1.total_cmp(&pts[b].1))
    });
    idx.dedup_by(|a, b| pts[*a] == pts[*b]);
    if idx.len() <= 2 {
        return idx;
    }
    let cross = |o: usize, a: usize, b: usize| {
        (pts[a].0 - pts[o].0) * (pts[b].1 - pts[o].1)
            - (pts[a].1 - pts[o].1) * (pts[b].0 - pts[o].0)
    };
    let mut hull: Vec<usize> = Vec::with_capacity(2 * idx.len());
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &usize>> = if pass == 0 {
            Box::new(idx.iter())
        } else {
            Box::new(idx.iter().rev())
        };
        for &p in iter {
            while hull.len() >= start + 2
                && cross(hull[hull.len() - 2], hull[hull.len() - 1], p) <= 0.0
            {
                hull.pop();
            }
            hull.push(p);
        }
        hull.pop();
    }
    hull
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tetrahedron_has_six_edges() {
        let t = [
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(0.0, 1.0, 0.0),
            Vec3::new(0.0, 0.0, 1.0),
            Vec3::new(0.1, 0.1, 0.1), // interior
        ];
        let e = hull_edges_3d(&t);
        assert_eq!(e.len(), 6);
        assert!(e.iter().all(|&(a, b)| a != 4 && b != 4));
    }

    #[test]
    fn cube_faces_are_outlined_without_diagonals() {
        let mut c = Vec::new();
        for i in 0..8 {
            c.push(Vec3::new(
                (i & 1) as f64,
                ((i >> 1) & 1) as f64,
                ((i >> 2) & 1) as f64,
            ));
        }
        assert_eq!(hull_edges_3d(&c).len(), 12);
    }

    #[test]
    fn degenerate_sets() {
        let square = [
            Vec3::new(0.0, 0.0, 5.0),
            Vec3::new(1.0, 0.0, 5.0),
            Vec3::new(1.0, 1.0, 5.0),
            Vec3::new(0.0, 1.0, 5.0),
            Vec3::new(0.5, 0.5, 5.0),
        ];
        assert_eq!(hull_edges_3d(&square).len(), 4);
        let line = [
            Vec3::zeros(),
            Vec3::new(1.0, 1.0, 1.0),
            Vec3::new(3.0, 3.0, 3.0),
        ];
        assert_eq!(hull_edges_3d(&line), vec![(0, 2)]);
        assert!(hull_edges_3d(&[Vec3::zeros()]).is_empty());
        assert!(hull_edges_3d(&[Vec3::zeros(), Vec3::zeros()]).is_empty());
        assert!(hull_edges_3d(&[]).is_empty());
        assert_eq!(
            convex_hull_2d(&[(0.0, 0.0), (2.0, 0.0), (1.0, 1.0), (1.0, 0.2)]).len(),
            3
        );
        assert_eq!(
            convex_hull_2d(&[(0.0, 0.0), (1.0, 1.0), (2.0, 2.0)]),
            vec![0, 2]
        );
    }
}

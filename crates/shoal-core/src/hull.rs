//! Distance from a point to the convex hull of a finite point set (the leaders' positions): the
//! containment objective measured geometrically, 0 when the follower is inside.
//!
//! Wolfe's minimum-norm-point algorithm (P. Wolfe, "Finding the nearest point in a polytope",
//! Math. Programming 11 (1976) 128–149) on the translated points q_i = p_i − x. It is exact after
//! finitely many steps, needs no hull facets, and handles degenerate sets (fewer than four
//! points, coplanar, collinear, repeated) without special cases.

use crate::Vec3;
use nalgebra::{SMatrix, SVector};

/// The nearest point of the hull and its distance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HullProjection {
    /// Euclidean distance from the query point to the hull (0 inside).
    pub distance: f64,
    /// The nearest point of the hull.
    pub nearest: Vec3,
}

/// Errors of [`distance_to_hull`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum HullError {
    /// No points were given.
    #[error("the convex hull of an empty set is empty")]
    Empty,
    /// A coordinate was NaN or infinite.
    #[error("non-finite coordinate in the hull query")]
    NonFinite,
}

/// Most points in a corral: four affinely independent points span 3-D, plus the newcomer
/// being tried (five points in 3-D are always affinely dependent, so the set never grows past
/// this; the bound is checked anyway).
const MAX_SET: usize = 5;

/// The current set of points (indices into the leaders) and their convex weights, on the
/// stack: a hull query allocates nothing (the recorder runs one per follower per recorded
/// step).
#[derive(Clone, Copy)]
struct Corral {
    index: [usize; MAX_SET],
    lambda: [f64; MAX_SET],
    len: usize,
}

impl Corral {
    fn of(i: usize) -> Self {
        let mut c = Corral {
            index: [0; MAX_SET],
            lambda: [0.0; MAX_SET],
            len: 1,
        };
        c.index[0] = i;
        c.lambda[0] = 1.0;
        c
    }
    fn indices(&self) -> &[usize] {
        &self.index[..self.len]
    }
    fn contains(&self, i: usize) -> bool {
        self.indices().contains(&i)
    }
    fn push(&mut self, i: usize) {
        self.index[self.len] = i;
        self.lambda[self.len] = 0.0;
        self.len += 1;
    }
    fn remove(&mut self, k: usize) {
        self.index.copy_within(k + 1..self.len, k);
        self.lambda.copy_within(k + 1..self.len, k);
        self.len -= 1;
    }
    /// Σ λ_k q_k.
    fn point(&self, q: impl Fn(usize) -> Vec3) -> Vec3 {
        self.indices()
            .iter()
            .zip(&self.lambda)
            .fold(Vec3::zeros(), |acc, (&i, &l)| acc + q(i) * l)
    }
}

/// Distance from `x` to conv(`points`). Allocates nothing.
pub fn distance_to_hull(x: &Vec3, points: &[Vec3]) -> Result<HullProjection, HullError> {
    if points.is_empty() {
        return Err(HullError::Empty);
    }
    if !x
        .iter()
        .chain(points.iter().flat_map(|p| p.iter()))
        .all(|v| v.is_finite())
    {
        return Err(HullError::NonFinite);
    }
    // the translated points q_i = p_i − x
    let q = |i: usize| points[i] - x;
    let scale = (0..points.len())
        .map(|i| q(i).norm_squared())
        .fold(0.0, f64::max)
        .max(1e-300);
    let tol = 1e-12 * scale;

    // start at the nearest point
    let first = (0..points.len())
        .min_by(|&a, &b| q(a).norm_squared().total_cmp(&q(b).norm_squared()))
        .unwrap_or(0);
    let mut set = Corral::of(first);
    let mut y = q(first);

    for _major in 0..(100 + 10 * points.len()) {
        // the point most "behind" y
        let (j, dot_j) = (0..points.len())
            .map(|i| (i, y.dot(&q(i))))
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .unwrap_or((first, 0.0));
        if y.norm_squared() - dot_j <= tol
            || set.contains(j)
            || y.norm_squared() <= tol * 1e-6
            || set.len == MAX_SET
        {
            break;
        }
        set.push(j);
        // minor cycle
        loop {
            let Some(mu) = affine_min_norm(q, set.indices()) else {
                // numerically dependent set: drop the newcomer and stop
                set.len -= 1;
                return Ok(finish(x, &set, q));
            };
            let mu = &mu[..set.len];
            if mu.iter().all(|&m| m > 1e-14) {
                set.lambda[..set.len].copy_from_slice(mu);
                break;
            }
            // step from lambda towards mu until a weight hits zero
            let lambda = &mut set.lambda[..set.len];
            let mut theta = 1.0f64;
            for (l, m) in lambda.iter().zip(mu) {
                if *m <= 1e-14 && l - m > 0.0 {
                    theta = theta.min(l / (l - m));
                }
            }
            for (l, m) in lambda.iter_mut().zip(mu) {
                *l = (1.0 - theta) * *l + theta * m;
            }
            let mut k = 0;
            while k < set.len {
                if set.lambda[k] <= 1e-14 {
                    set.remove(k);
                } else {
                    k += 1;
                }
            }
            let lambda = &mut set.lambda[..set.len];
            let sum: f64 = lambda.iter().sum();
            lambda.iter_mut().for_each(|l| *l /= sum);
            if set.len == 1 {
                break;
            }
        }
        y = set.point(q);
    }
    Ok(finish(x, &set, q))
}

fn finish(x: &Vec3, set: &Corral, q: impl Fn(usize) -> Vec3) -> HullProjection {
    let y = set.point(q);
    HullProjection {
        distance: y.norm(),
        nearest: x + y,
    }
}

/// Weights μ (Σμ = 1) of the minimum-norm point of the affine hull of {q_i : i ∈ set}: the
/// first `set.len()` entries of the result.
///
/// The (n+1)×(n+1) system [G 1; 1ᵀ 0] [μ; ν] = [0; 1] (G the Gram matrix) is solved by
/// nalgebra's LU of that size, on the stack (a set of two solves a 3×3 system, not the 6×6
/// of the largest set).
fn affine_min_norm(q: impl Fn(usize) -> Vec3, set: &[usize]) -> Option<[f64; MAX_SET]> {
    match set.len() {
        1 => kkt_solve::<2>(q, set),
        2 => kkt_solve::<3>(q, set),
        3 => kkt_solve::<4>(q, set),
        4 => kkt_solve::<5>(q, set),
        5 => kkt_solve::<6>(q, set),
        _ => None,
    }
}

/// [`affine_min_norm`] of a set of `D − 1` points.
#[inline]
fn kkt_solve<const D: usize>(q: impl Fn(usize) -> Vec3, set: &[usize]) -> Option<[f64; MAX_SET]>
where
    nalgebra::Const<D>: nalgebra::DimMin<nalgebra::Const<D>, Output = nalgebra::Const<D>>,
{
    let n = D - 1;
    let mut a = SMatrix::<f64, D, D>::zeros();
    for (r, &i) in set.iter().enumerate() {
        for (c, &j) in set.iter().enumerate() {
            a[(r, c)] = q(i).dot(&q(j));
        }
        a[(r, n)] = 1.0;
        a[(n, r)] = 1.0;
    }
    let mut b = SVector::<f64, D>::zeros();
    b[n] = 1.0;
    let sol = a.lu().solve(&b)?;
    let mut mu = [0.0; MAX_SET];
    mu[..n].copy_from_slice(&sol.as_slice()[..n]);
    mu[..n].iter().all(|m| m.is_finite()).then_some(mu)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Uniform numbers in [−1, 1) from a xorshift generator: the same on every machine.
    fn uniform(mut s: u64) -> impl FnMut() -> f64 {
        move || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        }
    }

    /// The system of [`affine_min_norm`] padded to 6×6 with identity rows and columns, solved
    /// by nalgebra's LU of that size: what the hull query solved before it solved each set's
    /// system at its own size.
    fn affine_min_norm_padded(q: impl Fn(usize) -> Vec3, set: &[usize]) -> Option<[f64; 5]> {
        let n = set.len();
        let mut a = SMatrix::<f64, 6, 6>::identity();
        for (r, &i) in set.iter().enumerate() {
            for (c, &j) in set.iter().enumerate() {
                a[(r, c)] = q(i).dot(&q(j));
            }
            a[(r, n)] = 1.0;
            a[(n, r)] = 1.0;
        }
        a[(n, n)] = 0.0;
        let mut b = SVector::<f64, 6>::zeros();
        b[n] = 1.0;
        let sol = a.lu().solve(&b)?;
        let mut mu = [0.0; MAX_SET];
        mu[..n].copy_from_slice(&sol.as_slice()[..n]);
        mu[..n].iter().all(|m| m.is_finite()).then_some(mu)
    }

    /// Each set's system solved at its own size gives the weights of the padded 6×6 system
    /// bit for bit (the padding's rows and columns are never pivots and leave the leading
    /// block's elimination alone), on random sets of one to five points: spread, repeated,
    /// collinear, coplanar, and at scales from 10⁻⁶ to 10⁶.
    #[test]
    fn each_sets_system_at_its_size_is_the_padded_system_bit_for_bit() {
        let mut r = uniform(0x5eed);
        let (mut compared, mut singular) = (0, 0);
        for case in 0..20_000 {
            let scale = 10f64.powi(case % 13 - 6);
            let mut p = [Vec3::zeros(); 5];
            for pt in &mut p {
                *pt = Vec3::new(r(), r(), r()) * scale;
            }
            match case % 4 {
                1 => p[2] = p[0],                                             // repeated
                2 => p[2] = p[0] + (p[1] - p[0]) * r(),                       // collinear
                3 => p[3] = p[0] + (p[1] - p[0]) * r() + (p[2] - p[0]) * r(), // coplanar
                _ => {}
            }
            let q = |i: usize| p[i];
            for n in 1..=5 {
                let set: Vec<usize> = (0..n).collect();
                let (own, padded) = (affine_min_norm(q, &set), affine_min_norm_padded(q, &set));
                let bits = |m: Option<[f64; 5]>| m.map(|m| m.map(f64::to_bits));
                assert_eq!(bits(own), bits(padded), "case {case}, {n} points");
                compared += 1;
                singular += usize::from(own.is_none());
            }
        }
        assert_eq!(compared, 100_000);
        // the degenerate sets do reach the singular path, and most sets do not
        assert!(singular > 1_000 && singular < 50_000, "{singular} singular");
    }

    fn tetra() -> Vec<Vec3> {
        vec![
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(0.0, 1.0, 0.0),
            Vec3::new(0.0, 0.0, 1.0),
        ]
    }

    fn d(x: [f64; 3], pts: &[Vec3]) -> f64 {
        distance_to_hull(&Vec3::from(x), pts).unwrap().distance
    }

    #[test]
    fn inside_on_and_outside_a_tetrahedron() {
        let t = tetra();
        assert!(d([0.1, 0.1, 0.1], &t) < 1e-12, "interior");
        assert!(d([0.0, 0.0, 0.0], &t) < 1e-12, "vertex");
        assert!(d([0.5, 0.5, 0.0], &t) < 1e-12, "edge");
        assert!(d([0.2, 0.2, 0.6], &t) < 1e-12, "face x+y+z = 1");
        // outside the slanted face: distance to the plane x + y + z = 1
        let r = distance_to_hull(&Vec3::new(1.0, 1.0, 1.0), &t).unwrap();
        assert!((r.distance - 2.0 / 3f64.sqrt()).abs() < 1e-12);
        assert!((r.nearest - Vec3::repeat(1.0 / 3.0)).norm() < 1e-12);
        // outside below a vertex region
        assert!((d([-1.0, -2.0, -2.0], &t) - 3.0).abs() < 1e-12);
        // outside an edge region: nearest is on the edge x-axis
        assert!((d([0.5, -1.0, -1.0], &t) - 2f64.sqrt()).abs() < 1e-12);
    }

    #[test]
    fn degenerate_sets_do_not_panic_and_are_exact() {
        // single point
        assert!((d([3.0, 4.0, 0.0], &[Vec3::zeros()]) - 5.0).abs() < 1e-12);
        // repeated points
        let rep = vec![Vec3::zeros(), Vec3::zeros(), Vec3::zeros()];
        assert!((d([0.0, 0.0, 2.0], &rep) - 2.0).abs() < 1e-12);
        // collinear: a segment from 0 to 2 on x
        let seg = vec![
            Vec3::zeros(),
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(2.0, 0.0, 0.0),
        ];
        assert!((d([1.5, 3.0, 4.0], &seg) - 5.0).abs() < 1e-12);
        assert!((d([4.0, 0.0, 0.0], &seg) - 2.0).abs() < 1e-12);
        assert!(d([0.7, 0.0, 0.0], &seg) < 1e-12);
        // coplanar: unit square in z = 0, point above the interior and beside it
        let sq = vec![
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(1.0, 1.0, 0.0),
            Vec3::new(0.0, 1.0, 0.0),
            Vec3::new(0.5, 0.5, 0.0),
        ];
        assert!((d([0.3, 0.6, 2.0], &sq) - 2.0).abs() < 1e-12);
        assert!((d([2.0, 0.5, 0.0], &sq) - 1.0).abs() < 1e-12);
        assert!(d([0.3, 0.6, 0.0], &sq) < 1e-12);
        // errors, not panics
        assert_eq!(distance_to_hull(&Vec3::zeros(), &[]), Err(HullError::Empty));
        assert_eq!(
            distance_to_hull(&Vec3::new(f64::NAN, 0.0, 0.0), &sq),
            Err(HullError::NonFinite)
        );
    }

    #[test]
    fn optimality_certificate_holds_on_random_clouds() {
        // The nearest point y is built as a convex combination (so it lies in the hull); it is
        // optimal iff the plane through y normal to x − y supports the hull (no point beyond it).
        // Also no random supporting plane may separate x from the hull by more than the distance.
        let mut rnd = uniform(0x2545_f491_4f6c_dd1d);
        for _case in 0..200 {
            let n = 1 + (rnd().abs() * 8.0) as usize;
            let pts: Vec<Vec3> = (0..n).map(|_| Vec3::new(rnd(), rnd(), rnd())).collect();
            let x = Vec3::new(rnd() * 2.0, rnd() * 2.0, rnd() * 2.0);
            let r = distance_to_hull(&x, &pts).unwrap();
            // the nearest point is in the hull: it is no farther than the distance reported,
            // and no supporting plane separates x from the hull by more than r.distance
            assert!((r.nearest - x).norm() - r.distance < 1e-12);
            let mut lower: f64 = 0.0;
            for _ in 0..200 {
                let u = Vec3::new(rnd(), rnd(), rnd()).normalize();
                let support = pts.iter().map(|p| u.dot(p)).fold(f64::MIN, f64::max);
                lower = lower.max(u.dot(&x) - support);
            }
            assert!(
                lower <= r.distance + 1e-9,
                "lower bound {lower} > {}",
                r.distance
            );
            // optimality: for the direction from the nearest point to x, no point lies beyond
            if r.distance > 1e-9 {
                let u = (x - r.nearest) / r.distance;
                let support = pts.iter().map(|p| u.dot(p)).fold(f64::MIN, f64::max);
                assert!(
                    (support - u.dot(&r.nearest)).abs() < 1e-9,
                    "not a supporting point"
                );
            }
        }
    }

    /// The exact nearest point of conv(points) by brute force, independent of Wolfe's method:
    /// x inside a tetrahedron of four of the points is at distance 0; otherwise the nearest point
    /// lies in a vertex, an edge or a triangle of the points, and is the projection of x on the
    /// affine hull of that subset whose barycentric weights are all ≥ 0.
    fn brute_force_nearest(x: &Vec3, pts: &[Vec3]) -> Vec3 {
        use nalgebra::{Matrix2, Matrix3, Vector2};
        let n = pts.len();
        let mut best = (f64::INFINITY, pts[0]);
        let mut consider = |y: Vec3| {
            let d = (x - y).norm();
            if d < best.0 {
                best = (d, y);
            }
        };
        for i in 0..n {
            consider(pts[i]);
            for j in i + 1..n {
                let e = pts[j] - pts[i];
                if e.norm_squared() > 1e-20 {
                    let t = (x - pts[i]).dot(&e) / e.norm_squared();
                    if (0.0..=1.0).contains(&t) {
                        consider(pts[i] + e * t);
                    }
                }
                for k in j + 1..n {
                    let (a, b) = (pts[j] - pts[i], pts[k] - pts[i]);
                    let g = Matrix2::new(a.dot(&a), a.dot(&b), a.dot(&b), b.dot(&b));
                    let r = Vector2::new((x - pts[i]).dot(&a), (x - pts[i]).dot(&b));
                    if g.determinant().abs() > 1e-12 * g.norm_squared() {
                        let st = g.try_inverse().unwrap() * r;
                        if st[0] >= 0.0 && st[1] >= 0.0 && st[0] + st[1] <= 1.0 {
                            consider(pts[i] + a * st[0] + b * st[1]);
                        }
                    }
                    for l in k + 1..n {
                        let m = Matrix3::from_columns(&[a, b, pts[l] - pts[i]]);
                        if let Some(inv) = m.try_inverse() {
                            let w = inv * (x - pts[i]);
                            if w.iter().all(|&v| v >= 0.0) && w.sum() <= 1.0 {
                                consider(*x);
                            }
                        }
                    }
                }
            }
        }
        best.1
    }

    /// Wolfe's method against the brute force on random clouds of 1 to 8 points, the query
    /// point inside, near and far: the same nearest point and distance to 1e-9, and a nearest
    /// point that is a convex combination (the weights Wolfe's minor cycle keeps ≥ 0).
    #[test]
    fn nearest_point_equals_the_brute_force_on_random_clouds() {
        let mut rnd = uniform(0x9e37_79b9_7f4a_7c15);
        let mut outside = 0;
        for case in 0..2000 {
            let n = 1 + case % 8;
            let pts: Vec<Vec3> = (0..n).map(|_| Vec3::new(rnd(), rnd(), rnd())).collect();
            let reach = [0.5, 1.5, 4.0][case % 3];
            let x = Vec3::new(rnd(), rnd(), rnd()) * reach;
            let r = distance_to_hull(&x, &pts).unwrap();
            let want = brute_force_nearest(&x, &pts);
            assert!(
                (r.nearest - want).norm() < 1e-9,
                "case {case}: nearest {} where the brute force finds {want} ({pts:?}, x = {x})",
                r.nearest
            );
            assert!(((x - want).norm() - r.distance).abs() < 1e-9, "case {case}");
            outside += usize::from(r.distance > 1e-6);
        }
        assert!(
            outside > 1000 && outside < 2000,
            "{outside} of 2000 outside"
        );
    }
}

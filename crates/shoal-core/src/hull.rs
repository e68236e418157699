//! Distance from a point to the convex hull of a finite point set (the leaders' positions): the
//! containment objective measured geometrically, 0 when the follower is inside.
//!
//! Wolfe's minimum-norm-point algorithm (P. Wolfe, "Finding the nearest point in a polytope",
//! Math. Programming 11 (1976) 128–149) on the translated points q_i = p_i − x. It is exact after
//! finitely many steps, needs no hull facets, and handles degenerate sets (fewer than four
//! points, coplanar, collinear, repeated) without special cases.

use crate::Vec3;
use nalgebra::{DMatrix, DVector};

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

/// Distance from `x` to conv(`points`).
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
    let q: Vec<Vec3> = points.iter().map(|p| p - x).collect();
    let scale = q
        .iter()
        .map(|v| v.norm_squared())
        .fold(0.0, f64::max)
        .max(1e-300);
    let tol = 1e-12 * scale;

    // start at the nearest point
    let first = (0..q.len())
        .min_by(|&a, &b| q[a].norm_squared().total_cmp(&q[b].norm_squared()))
        .unwrap_or(0);
    let mut set: Vec<usize> = vec![first];
    let mut lambda: Vec<f64> = vec![1.0];
    let mut y = q[first];

    for _major in 0..(100 + 10 * q.len()) {
        // the point most "behind" y
        let (j, dot_j) = (0..q.len())
            .map(|i| (i, y.dot(&q[i])))
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .unwrap_or((first, 0.0));
        if y.norm_squared() - dot_j <= tol || set.contains(&j) || y.norm_squared() <= tol * 1e-6 {
            break;
        }
        set.push(j);
        lambda.push(0.0);
        // minor cycle
        loop {
            let mu = match affine_min_norm(&q, &set) {
                Some(mu) => mu,
                None => {
                    // numerically dependent set: drop the newcomer and stop
                    set.pop();
                    lambda.pop();
                    return Ok(finish(x, &q, &set, &lambda));
                }
            };
            if mu.iter().all(|&m| m > 1e-14) {
                lambda = mu;
                break;
            }
            // step from lambda towards mu until a weight hits zero
            let mut theta = 1.0f64;
            for (l, m) in lambda.iter().zip(&mu) {
                if *m <= 1e-14 && l - m > 0.0 {
                    theta = theta.min(l / (l - m));
                }
            }
            for (l, m) in lambda.iter_mut().zip(&mu) {
                *l = (1.0 - theta) * *l + theta * m;
            }
            let mut k = 0;
            while k < set.len() {
                if lambda[k] <= 1e-14 {
                    set.remove(k);
                    lambda.remove(k);
                } else {
                    k += 1;
                }
            }
            let sum: f64 = lambda.iter().sum();
            lambda.iter_mut().for_each(|l| *l /= sum);
            if set.len() == 1 {
                break;
            }
        }
        y = set
            .iter()
            .zip(&lambda)
            .fold(Vec3::zeros(), |acc, (&i, &l)| acc + q[i] * l);
    }
    Ok(finish(x, &q, &set, &lambda))
}

fn finish(x: &Vec3, q: &[Vec3], set: &[usize], lambda: &[f64]) -> HullProjection {
    let y = set
        .iter()
        .zip(lambda)
        .fold(Vec3::zeros(), |acc, (&i, &l)| acc + q[i] * l);
    HullProjection {
        distance: y.norm(),
        nearest: x + y,
    }
}

/// Weights μ (Σμ = 1) of the minimum-norm point of the affine hull of {q_i : i ∈ set}.
fn affine_min_norm(q: &[Vec3], set: &[usize]) -> Option<Vec<f64>> {
    let n = set.len();
    let mut a = DMatrix::<f64>::zeros(n + 1, n + 1);
    for (r, &i) in set.iter().enumerate() {
        for (c, &j) in set.iter().enumerate() {
            a[(r, c)] = q[i].dot(&q[j]);
        }
        a[(r, n)] = 1.0;
        a[(n, r)] = 1.0;
    }
    let mut b = DVector::<f64>::zeros(n + 1);
    b[n] = 1.0;
    let sol = a.lu().solve(&b)?;
    let mu: Vec<f64> = (0..n).map(|k| sol[k]).collect();
    mu.iter().all(|m| m.is_finite()).then_some(mu)
}

#[cfg(test)]
mod tests {
    use super::*;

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
        let mut s = 0x2545_f491_4f6c_dd1du64;
        let mut rnd = || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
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
}

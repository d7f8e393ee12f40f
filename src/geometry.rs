//! Exact geometry of the circular particles: signed distance and where a grid link crosses a
//! particle surface. The sharp-interface electric scheme and the immersed-boundary flow scheme both
//! locate the interface from these, never from a smeared indicator.

use nalgebra::Vector2;

/// A circle of centre `center` and radius `radius` (nondimensional units).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Circle {
    /// Centre.
    pub center: Vector2<f64>,
    /// Radius.
    pub radius: f64,
}

impl Circle {
    /// A circle.
    pub fn new(center: Vector2<f64>, radius: f64) -> Self {
        Circle { center, radius }
    }

    /// Signed distance to the surface: negative inside, positive outside.
    #[inline]
    pub fn signed_distance(&self, p: Vector2<f64>) -> f64 {
        (p - self.center).norm() - self.radius
    }

    /// True when `p` is strictly inside.
    #[inline]
    pub fn contains(&self, p: Vector2<f64>) -> bool {
        (p - self.center).norm_squared() < self.radius * self.radius
    }

    /// Where the segment from `p` to `q` crosses the surface, as the fraction `t` in `[0, 1]` of the
    /// way from `p` (the crossing point is `p + t (q - p)`), when exactly one of the two points is
    /// inside. `None` when both are on the same side. Exact root of `|p + t(q-p) - c|^2 = r^2`,
    /// computed in the cancellation-free form.
    pub fn segment_crossing(&self, p: Vector2<f64>, q: Vector2<f64>) -> Option<f64> {
        let p_in = self.contains(p);
        if p_in == self.contains(q) {
            return None;
        }
        let d = q - p;
        let m = p - self.center;
        let a = d.norm_squared();
        let b = m.dot(&d);
        let c = m.norm_squared() - self.radius * self.radius;
        let disc = (b * b - a * c).max(0.0).sqrt();
        // Roots (-b -+ disc)/a; each written in the form that avoids cancellation.
        let t = if p_in {
            // Inside -> outside (c < 0): the larger root.
            if b >= 0.0 {
                -c / (b + disc)
            } else {
                (-b + disc) / a
            }
        } else if b <= 0.0 {
            // Outside -> inside (c >= 0, moving towards the centre): the smaller root.
            c / (-b + disc)
        } else {
            (-b - disc) / a
        };
        let t = if t.is_finite() { t } else { 0.0 };
        Some(t.clamp(0.0, 1.0))
    }

    /// Gap between the surfaces of two circles (negative when they overlap).
    pub fn gap(&self, other: &Circle) -> f64 {
        (self.center - other.center).norm() - self.radius - other.radius
    }

    /// Outward unit normal at the surface point nearest to `p`.
    pub fn normal(&self, p: Vector2<f64>) -> Vector2<f64> {
        let r = p - self.center;
        let n = r.norm();
        if n > 0.0 {
            r / n
        } else {
            Vector2::new(1.0, 0.0)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crossing_is_exact_in_both_directions() {
        let c = Circle::new(Vector2::new(0.3, -0.2), 1.0);
        let inside = Vector2::new(0.5, 0.1);
        let outside = Vector2::new(2.0, 0.4);
        let t = c.segment_crossing(inside, outside).unwrap();
        let x = inside + t * (outside - inside);
        assert!((c.signed_distance(x)).abs() < 1e-14);
        let s = c.segment_crossing(outside, inside).unwrap();
        assert!((s - (1.0 - t)).abs() < 1e-14);
        assert!(c.segment_crossing(inside, inside * 0.5).is_none());
        assert!(c
            .segment_crossing(Vector2::new(3.0, 0.0), Vector2::new(4.0, 0.0))
            .is_none());
    }

    #[test]
    fn crossing_near_tangent_and_near_endpoints() {
        let c = Circle::new(Vector2::zeros(), 1.0);
        for &(px, qx) in &[
            (0.999_999_999, 1.5),
            (0.0, 1.000_000_001),
            (-0.2, 1.0 + 1e-15),
        ] {
            let (p, q) = (Vector2::new(px, 0.0), Vector2::new(qx, 0.0));
            if let Some(t) = c.segment_crossing(p, q) {
                let x = p + t * (q - p);
                assert!((x.x - 1.0).abs() < 1e-12, "{px} {qx} {t}");
            }
        }
        // A chord far from the centre.
        let p = Vector2::new(0.1, 0.99);
        let q = Vector2::new(0.1, 1.2);
        let t = c.segment_crossing(p, q).unwrap();
        assert!((c.signed_distance(p + t * (q - p))).abs() < 1e-14);
    }
}

//! Plane geometry of the BS array frame (docs/model.md §2), with nalgebra.
//!
//! The BS ULA sits at `Q_BS` with unit axis `e_x`. A ULA sees only `cos φ`, so the scene lives in
//! the half-plane in front of the array: `(Q − Q_BS)·e_y > 0` with `e_y` the axis turned +90°.
use nalgebra::Vector2;

/// The array frame: BS position and unit axis direction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArrayFrame {
    pub origin: Vector2<f64>,
    pub axis: Vector2<f64>,
}

impl Default for ArrayFrame {
    fn default() -> Self {
        ArrayFrame {
            origin: Vector2::zeros(),
            axis: Vector2::new(1.0, 0.0),
        }
    }
}

/// Distance, direction cosine and their gradients of a point seen from the array.
#[derive(Debug, Clone, Copy)]
pub struct LineOfSight {
    /// ‖Q − Q_BS‖ in m.
    pub distance: f64,
    /// cos φ = (Q − Q_BS)·e_x / ‖Q − Q_BS‖.
    pub cos: f64,
    /// ∂distance/∂Q (the unit vector towards Q).
    pub d_distance: Vector2<f64>,
    /// ∂cos φ/∂Q = e_x/d − (r·e_x) r/d³.
    pub d_cos: Vector2<f64>,
}

impl ArrayFrame {
    pub fn new(origin: [f64; 2], axis: [f64; 2]) -> Self {
        let a = Vector2::new(axis[0], axis[1]);
        ArrayFrame {
            origin: Vector2::new(origin[0], origin[1]),
            axis: a / a.norm(),
        }
    }

    /// The broadside direction e_y (axis turned by +90°).
    pub fn normal(&self) -> Vector2<f64> {
        Vector2::new(-self.axis.y, self.axis.x)
    }

    /// Geometry of point `q` seen from the array.
    pub fn line_of_sight(&self, q: Vector2<f64>) -> LineOfSight {
        let r = q - self.origin;
        let d = r.norm();
        let rx = r.dot(&self.axis);
        LineOfSight {
            distance: d,
            cos: rx / d,
            d_distance: r / d,
            d_cos: self.axis / d - r * (rx / (d * d * d)),
        }
    }

    /// Signed distance of `q` in front of the array (> 0 in the valid half-plane).
    pub fn depth(&self, q: Vector2<f64>) -> f64 {
        (q - self.origin).dot(&self.normal())
    }

    /// The point at range `distance` and angle `angle` (rad, from the axis) in front of the array.
    pub fn point(&self, distance: f64, angle: f64) -> Vector2<f64> {
        self.origin + (self.axis * angle.cos() + self.normal() * angle.sin()) * distance
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_of_sight_gradients_match_finite_differences() {
        let f = ArrayFrame::new([1.0, -2.0], [0.6, 0.8]);
        let q = f.point(17.0, 0.7);
        let los = f.line_of_sight(q);
        assert!((los.distance - 17.0).abs() < 1e-12);
        assert!((los.cos - 0.7f64.cos()).abs() < 1e-12);
        let h = 1e-6;
        for i in 0..2 {
            let mut e = Vector2::zeros();
            e[i] = h;
            let p = f.line_of_sight(q + e);
            let m = f.line_of_sight(q - e);
            assert!(((p.distance - m.distance) / (2.0 * h) - los.d_distance[i]).abs() < 1e-8);
            assert!(((p.cos - m.cos) / (2.0 * h) - los.d_cos[i]).abs() < 1e-8);
        }
        assert!(f.depth(q) > 0.0);
    }
}

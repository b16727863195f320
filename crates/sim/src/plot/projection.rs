//! Map projections used by the figures.

use cinedome_coverage::geometry::Vec3;

/// Orthographic view of world points from azimuth `yaw` and elevation `pitch` (radians):
/// returns (screen x, screen y) with screen y up.
#[derive(Debug, Clone, Copy)]
pub struct Orthographic {
    pub yaw: f64,
    pub pitch: f64,
}

impl Orthographic {
    /// The usual isometric-looking view from the south-west, 30° above the horizon.
    pub fn isometric() -> Self {
        Orthographic { yaw: -std::f64::consts::FRAC_PI_4 - std::f64::consts::FRAC_PI_2, pitch: 0.5 }
    }

    /// Screen coordinates of a world point.
    pub fn project(&self, p: &Vec3) -> (f64, f64) {
        let (sy, cy) = self.yaw.sin_cos();
        let (sp, cp) = self.pitch.sin_cos();
        // right = (−sinψ, cosψ, 0); up = (−sinβ cosψ, −sinβ sinψ, cosβ)
        (-sy * p.x + cy * p.y, -sp * cy * p.x - sp * sy * p.y + cp * p.z)
    }

    /// Depth toward the viewer (larger is nearer).
    pub fn depth(&self, p: &Vec3) -> f64 {
        let (sy, cy) = self.yaw.sin_cos();
        let (sp, cp) = self.pitch.sin_cos();
        cp * cy * p.x + cp * sy * p.y + sp * p.z
    }
}

/// Lambert azimuthal equal-area projection of the upper hemisphere seen from above:
/// unit direction → (x, y) with ρ = 2 sin(θ/2); the equator maps to ρ = √2.
pub fn azimuthal(u: &Vec3) -> (f64, f64) {
    let theta = u.xy().norm().atan2(u.z);
    let rho = 2.0 * (theta / 2.0).sin();
    let phi = u.y.atan2(u.x);
    (rho * phi.cos(), rho * phi.sin())
}

/// Inverse of [`azimuthal`]: `None` outside the disc of the hemisphere.
pub fn azimuthal_inverse(x: f64, y: f64) -> Option<Vec3> {
    let rho = x.hypot(y);
    if rho > std::f64::consts::SQRT_2 {
        return None;
    }
    let theta = 2.0 * (rho / 2.0).asin();
    let phi = y.atan2(x);
    Some(Vec3::new(theta.sin() * phi.cos(), theta.sin() * phi.sin(), theta.cos()))
}

/// Points along the minor great-circle arc from `a` to `b` (unit vectors), both included.
pub fn great_arc(a: &Vec3, b: &Vec3, segments: usize) -> Vec<Vec3> {
    let segments = segments.max(1);
    (0..=segments)
        .map(|k| {
            let s = k as f64 / segments as f64;
            let p = a * (1.0 - s) + b * s;
            let n = p.norm();
            if n > 1e-12 { p / n } else { *a }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use cinedome_coverage::geometry::Spherical;

    #[test]
    fn azimuthal_round_trip_and_equal_area_rim() {
        for &(polar, azimuth) in
            &[(0.0, 0.0), (0.3, 1.0), (1.2, -2.5), (std::f64::consts::FRAC_PI_2, 3.0)]
        {
            let u = Spherical { polar, azimuth }.unit();
            let (x, y) = azimuthal(&u);
            let back = azimuthal_inverse(x, y).unwrap();
            assert!((back - u).norm() < 1e-9, "{polar} {azimuth}");
        }
        let (x, y) = azimuthal(&Vec3::x());
        assert!((x.hypot(y) - std::f64::consts::SQRT_2).abs() < 1e-12);
        assert!(azimuthal_inverse(1.5, 0.0).is_none());
    }

    #[test]
    fn orthographic_keeps_lengths_perpendicular_to_the_view() {
        let view = Orthographic { yaw: 0.3, pitch: 0.4 };
        let (sy, cy) = view.yaw.sin_cos();
        let right = Vec3::new(-sy, cy, 0.0);
        let (x, y) = view.project(&(3.0 * right));
        assert!((x - 3.0).abs() < 1e-12 && y.abs() < 1e-12);
        let toward = Vec3::new(cy * 0.4f64.cos(), sy * 0.4f64.cos(), 0.4f64.sin());
        let (x, y) = view.project(&toward);
        assert!(x.abs() < 1e-12 && y.abs() < 1e-12, "the view direction projects to a point");
        assert!((view.depth(&toward) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn arcs_stay_on_the_sphere() {
        let arc = great_arc(&Vec3::x(), &Vec3::y(), 8);
        assert_eq!(arc.len(), 9);
        assert!(arc.iter().all(|p| (p.norm() - 1.0).abs() < 1e-12));
        assert!((arc[4] - Vec3::new(1.0, 1.0, 0.0).normalize()).norm() < 1e-12);
    }
}

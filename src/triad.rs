//! Dual-vector (TRIAD) attitude determination, eq. (10) (PSINS `dv2atti`).

use nalgebra::{Matrix3, Vector3};

/// C_B^A from two reference vectors `r1`, `r2` in frame A and their observations `o1`, `o2` in frame B
/// (r = C_B^A o). The first pair is matched exactly in direction; the second fixes the rotation about it.
/// Units cancel. Returns `None` when a vector is zero or the pair is collinear.
pub fn triad(
    r1: &Vector3<f64>,
    r2: &Vector3<f64>,
    o1: &Vector3<f64>,
    o2: &Vector3<f64>,
) -> Option<Matrix3<f64>> {
    let a = frame(r1, r2)?;
    let b = frame(o1, o2)?;
    Some(a * b.transpose())
}

/// Orthonormal triad [v1, v1×v2, (v1×v2)×v1], normalised column by column.
fn frame(v1: &Vector3<f64>, v2: &Vector3<f64>) -> Option<Matrix3<f64>> {
    let x = v1.try_normalize(0.0)?;
    let y = v1.cross(v2);
    let y_norm = y.norm();
    if y_norm.is_nan() || y_norm <= 1e-12 * v1.norm() * v2.norm() {
        return None;
    }
    let y = y / y_norm;
    let z = y.cross(&x);
    Some(Matrix3::from_columns(&[x, y, z]))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::attitude::euler_to_dcm;
    use crate::earth::DEG;

    #[test]
    fn recovers_known_rotations() {
        for &(p, r, y) in &[(1.0, -2.0, 30.0), (45.0, 80.0, -170.0), (-10.0, 0.0, 91.0)] {
            let c = euler_to_dcm(&Vector3::new(p * DEG, r * DEG, y * DEG));
            let r1 = Vector3::new(0.3, -1.0, 2.0);
            let r2 = Vector3::new(5.0, 0.1, -0.4);
            let got = triad(&r1, &r2, &(c.transpose() * r1), &(c.transpose() * r2)).unwrap();
            assert!((got - c).norm() < 1e-14);
        }
    }

    #[test]
    fn scale_of_the_vectors_does_not_matter() {
        let c = euler_to_dcm(&Vector3::new(0.2, 0.1, -0.3));
        let (r1, r2) = (Vector3::new(0.0, 0.0, 9.8), Vector3::new(0.0, 7e-5, 4e-5));
        let a = triad(&r1, &r2, &(c.transpose() * r1), &(c.transpose() * r2)).unwrap();
        let b = triad(
            &(r1 * 3.0),
            &(r2 * 1e-3),
            &(c.transpose() * r1),
            &(c.transpose() * r2 * 7.0),
        )
        .unwrap();
        assert!((a - b).norm() < 1e-10);
    }

    #[test]
    fn degenerate_pairs_are_rejected() {
        let v = Vector3::new(1.0, 2.0, 3.0);
        assert!(triad(&v, &(v * 2.0), &v, &Vector3::x()).is_none());
        assert!(triad(&Vector3::zeros(), &v, &v, &Vector3::x()).is_none());
    }
}

//! Euler angles, direction cosine matrices and quaternions in the PSINS convention (docs/alignment.md §1.2).
//!
//! Navigation frame ENU, body frame Right-Forward-Up, `att = [pitch θ, roll γ, yaw ψ]` (rad), rotated
//! yaw, pitch, roll: C_b^n = Rz(ψ) Rx(θ) Ry(γ). Yaw is positive counter-clockwise (north toward west);
//! the compass heading is (−ψ) mod 360°. Quaternions are scalar-first Hamilton (nalgebra's convention).

use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};

/// Euler angles [pitch, roll, yaw], rad.
pub type Euler = Vector3<f64>;

/// C_b^n from [pitch, roll, yaw] (PSINS `a2mat`).
pub fn euler_to_dcm(att: &Euler) -> Matrix3<f64> {
    let (sp, cp) = att[0].sin_cos();
    let (sr, cr) = att[1].sin_cos();
    let (sy, cy) = att[2].sin_cos();
    Matrix3::new(
        cr * cy - sp * sr * sy,
        -cp * sy,
        sr * cy + sp * cr * sy,
        cr * sy + sp * sr * cy,
        cp * cy,
        sr * sy - sp * cr * cy,
        -cp * sr,
        sp,
        cp * cr,
    )
}

/// [pitch, roll, yaw] from C_b^n (PSINS `m2att`); pitch is clamped at ±90°.
pub fn dcm_to_euler(c: &Matrix3<f64>) -> Euler {
    let pitch = c[(2, 1)].clamp(-1.0, 1.0).asin();
    if c[(2, 1)].abs() <= 0.999_999 {
        Vector3::new(
            pitch,
            (-c[(2, 0)]).atan2(c[(2, 2)]),
            (-c[(0, 1)]).atan2(c[(1, 1)]),
        )
    } else {
        // Gimbal lock: roll and yaw are not separable; PSINS sets roll from the first row.
        Vector3::new(pitch, c[(0, 2)].atan2(c[(0, 0)]), 0.0)
    }
}

/// q_b^n from [pitch, roll, yaw].
pub fn euler_to_quat(att: &Euler) -> UnitQuaternion<f64> {
    UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(euler_to_dcm(att)))
}

/// [pitch, roll, yaw] from q_b^n.
pub fn quat_to_euler(q: &UnitQuaternion<f64>) -> Euler {
    dcm_to_euler(q.to_rotation_matrix().matrix())
}

/// Unit quaternion from a DCM that is orthonormal to rounding.
pub fn dcm_to_quat(c: &Matrix3<f64>) -> UnitQuaternion<f64> {
    UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(*c))
}

/// Compass heading (clockwise from north) from yaw, both rad; result in [0, 2π).
pub fn heading(yaw: f64) -> f64 {
    let h = (-yaw).rem_euclid(std::f64::consts::TAU);
    if h >= std::f64::consts::TAU {
        0.0
    } else {
        h
    }
}

/// An attitude as the tools report it: PSINS Euler angles, compass heading and q_b^n, all from
/// one C_b^n, and the 1σ per angle. The attitude CSV, the daemon's answers and the offline summary
/// are all made from this one conversion, so they agree bit for bit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Angles {
    /// Pitch, deg.
    pub pitch_deg: f64,
    /// Roll, deg.
    pub roll_deg: f64,
    /// Yaw (counter-clockwise), deg.
    pub yaw_deg: f64,
    /// Compass heading (clockwise from north), deg.
    pub heading_deg: f64,
    /// q_b^n [w, x, y, z] (body RFU → nav ENU).
    pub q_b_n: [f64; 4],
    /// 1σ of [pitch, roll, yaw], deg.
    pub sigma_deg: [f64; 3],
}

impl Angles {
    /// From C_b^n and the 1σ of [pitch, roll, yaw] (rad).
    pub fn new(c_b_to_n: &Matrix3<f64>, sigma: &Vector3<f64>) -> Angles {
        let att = dcm_to_euler(c_b_to_n).map(f64::to_degrees);
        let q = dcm_to_quat(c_b_to_n);
        let s = sigma.map(f64::to_degrees);
        Angles {
            pitch_deg: att[0],
            roll_deg: att[1],
            yaw_deg: att[2],
            heading_deg: heading(att[2].to_radians()).to_degrees(),
            q_b_n: [q.w, q.i, q.j, q.k],
            sigma_deg: [s[0], s[1], s[2]],
        }
    }
}

/// Aerospace Euler angles [roll φ, pitch θ, heading ψ] (rad) of a NED attitude for an FRD body:
/// C_b^n = Rz(ψ)·Ry(θ)·Rx(φ), heading clockwise from north.
pub type NedEuler = Vector3<f64>;

/// C_frd^ned from aerospace [roll, pitch, heading] (rad).
pub fn ned_euler_to_dcm(att: &NedEuler) -> Matrix3<f64> {
    let (sr, cr) = att[0].sin_cos();
    let (sp, cp) = att[1].sin_cos();
    let (sh, ch) = att[2].sin_cos();
    Matrix3::new(
        ch * cp,
        ch * sp * sr - sh * cr,
        ch * sp * cr + sh * sr,
        sh * cp,
        sh * sp * sr + ch * cr,
        sh * sp * cr - ch * sr,
        -sp,
        cp * sr,
        cp * cr,
    )
}

/// Aerospace [roll, pitch, heading] (rad) from C_frd^ned; pitch is clamped at ±90°, heading in
/// [0, 2π). At ±90° pitch (gimbal lock) roll is set to 0 and the rotation given to the heading.
pub fn dcm_to_ned_euler(c: &Matrix3<f64>) -> NedEuler {
    let pitch = (-c[(2, 0)]).clamp(-1.0, 1.0).asin();
    let (roll, psi) = if c[(2, 0)].abs() <= 0.999_999 {
        (c[(2, 1)].atan2(c[(2, 2)]), c[(1, 0)].atan2(c[(0, 0)]))
    } else {
        (0.0, (-c[(0, 1)]).atan2(c[(1, 1)]))
    };
    Vector3::new(roll, pitch, heading(-psi))
}

/// An attitude in the aerospace convention: NED navigation frame, FRD body, aerospace Euler
/// angles and q_b^ned, all from the one C_b^n (RFU → ENU) the methods give, renamed exactly
/// ([`crate::frames::enu_to_ned`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NedAngles {
    /// Roll (right side down positive), deg.
    pub roll_deg: f64,
    /// Pitch (nose up positive), deg.
    pub pitch_deg: f64,
    /// Heading (clockwise from north), deg, in [0, 360).
    pub heading_deg: f64,
    /// q_b^ned [w, x, y, z] (body FRD → nav NED).
    pub q_b_ned: [f64; 4],
    /// 1σ of [roll, pitch, heading], deg: the method's 1σ of the PSINS [roll, pitch, yaw]
    /// (docs/alignment.md §1), which are the same angles to first order in the tilt.
    pub sigma_deg: [f64; 3],
}

impl NedAngles {
    /// From C_b^n (body RFU → nav ENU) and the 1σ of PSINS [pitch, roll, yaw] (rad).
    pub fn new(c_b_to_n: &Matrix3<f64>, sigma: &Vector3<f64>) -> NedAngles {
        let c = crate::frames::enu_to_ned(c_b_to_n);
        let att = dcm_to_ned_euler(&c).map(f64::to_degrees);
        let q = dcm_to_quat(&c);
        let s = sigma.map(f64::to_degrees);
        NedAngles {
            roll_deg: att[0],
            pitch_deg: att[1],
            heading_deg: att[2],
            q_b_ned: [q.w, q.i, q.j, q.k],
            sigma_deg: [s[1], s[0], s[2]],
        }
    }
}

/// Wraps an angle difference into (−π, π], rad.
pub fn wrap_pi(a: f64) -> f64 {
    let w = a.rem_euclid(std::f64::consts::TAU);
    if w > std::f64::consts::PI {
        w - std::f64::consts::TAU
    } else {
        w
    }
}

/// `c_b_to_n` turned about n's up by `angle` (rad, counter-clockwise): the rotation about up
/// times it, which keeps its pitch and roll and increases its yaw by `angle`. Only the first two
/// rows change (the rotation's third row is up's).
pub fn turned_about_up(angle: f64, c_b_to_n: &Matrix3<f64>) -> Matrix3<f64> {
    let (s, c) = angle.sin_cos();
    let mut turned = *c_b_to_n;
    for j in 0..3 {
        let (x, y) = (c_b_to_n[(0, j)], c_b_to_n[(1, j)]);
        turned[(0, j)] = c * x - s * y;
        turned[(1, j)] = s * x + c * y;
    }
    turned
}

/// The yaw of `to` less the yaw of `from` (both C_b^n; rad, wrapped to (−π, π]): the yaws of
/// [`dcm_to_euler`], ψ = atan2(−C₀₁, C₁₁), differenced in one atan2.
pub fn yaw_difference(to: &Matrix3<f64>, from: &Matrix3<f64>) -> f64 {
    let (a, b) = (-to[(0, 1)], to[(1, 1)]);
    let (c, d) = (-from[(0, 1)], from[(1, 1)]);
    (a * d - b * c).atan2(b * d + a * c)
}

/// Euler-angle error of an estimate against truth, [pitch, roll, yaw] differences wrapped to ±π, rad.
pub fn euler_error(estimate: &Matrix3<f64>, truth: &Matrix3<f64>) -> Euler {
    let d = dcm_to_euler(estimate) - dcm_to_euler(truth);
    Vector3::new(wrap_pi(d[0]), wrap_pi(d[1]), wrap_pi(d[2]))
}

/// Misalignment φ (rad, in n) of an estimate, C_b^{n'} = (I − φ×) C_b^n, to first order in |φ|:
/// the axial vector of the antisymmetric part of C_b^n (C_b^{n'})ᵀ = I + φ×.
pub fn misalignment(estimate: &Matrix3<f64>, truth: &Matrix3<f64>) -> Vector3<f64> {
    let m = truth * estimate.transpose();
    Vector3::new(
        m[(2, 1)] - m[(1, 2)],
        m[(0, 2)] - m[(2, 0)],
        m[(1, 0)] - m[(0, 1)],
    ) / 2.0
}

/// Skew-symmetric cross-product matrix [v×].
pub fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v[2], v[1], v[2], 0.0, -v[0], -v[1], v[0], 0.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::earth::DEG;

    #[test]
    fn dcm_matches_elementary_rotations() {
        let att = Vector3::new(10.0 * DEG, -20.0 * DEG, 30.0 * DEG);
        let rz = Rotation3::from_axis_angle(&Vector3::z_axis(), att[2]);
        let rx = Rotation3::from_axis_angle(&Vector3::x_axis(), att[0]);
        let ry = Rotation3::from_axis_angle(&Vector3::y_axis(), att[1]);
        let c = (rz * rx * ry).into_inner();
        assert!((euler_to_dcm(&att) - c).norm() < 1e-15);
    }

    #[test]
    fn euler_round_trips_through_dcm_and_quaternion() {
        for &(p, r, y) in &[
            (1.0, -2.0, 30.0),
            (-45.0, 170.0, -179.0),
            (89.0, 5.0, 90.0),
            (0.0, 0.0, 0.0),
            (-60.0, -120.0, 135.0),
        ] {
            let att = Vector3::new(p * DEG, r * DEG, y * DEG);
            let back = dcm_to_euler(&euler_to_dcm(&att));
            assert!((back - att).norm() < 1e-12, "{att:?} -> {back:?}");
            let back = quat_to_euler(&euler_to_quat(&att));
            assert!((back - att).norm() < 1e-12, "{att:?} -> {back:?}");
        }
    }

    #[test]
    fn yaw_is_counter_clockwise_and_heading_clockwise() {
        // Yaw 30°: the forward axis points north-west, so its east component is negative.
        let c = euler_to_dcm(&Vector3::new(0.0, 0.0, 30.0 * DEG));
        assert!(c[(0, 1)] < 0.0);
        assert!((heading(30.0 * DEG) - 330.0 * DEG).abs() < 1e-12);
        assert!((heading(-90.0 * DEG) - 90.0 * DEG).abs() < 1e-12);
        assert_eq!(heading(0.0), 0.0);
    }

    #[test]
    fn ned_angles_are_the_aerospace_sequence_of_the_renamed_rotation() {
        let rz = |a: f64| Rotation3::from_axis_angle(&Vector3::z_axis(), a);
        let ry = |a: f64| Rotation3::from_axis_angle(&Vector3::y_axis(), a);
        let rx = |a: f64| Rotation3::from_axis_angle(&Vector3::x_axis(), a);
        for &(r, p, h) in &[
            (1.0, -2.0, 30.0),
            (-120.0, 45.0, 359.0),
            (5.0, -89.0, 180.0),
            (0.0, 0.0, 0.0),
        ] {
            let att = Vector3::new(r * DEG, p * DEG, h * DEG);
            let c = (rz(att[2]) * ry(att[1]) * rx(att[0])).into_inner();
            assert!((ned_euler_to_dcm(&att) - c).norm() < 1e-15);
            let back = dcm_to_ned_euler(&c);
            let d = back - att;
            assert!(
                d[0].abs() < 1e-12 && d[1].abs() < 1e-12 && wrap_pi(d[2]).abs() < 1e-12,
                "{att:?} -> {back:?}"
            );
        }
        // Gimbal lock: the rotation survives, roll goes to 0.
        let c = ned_euler_to_dcm(&Vector3::new(0.0, 90.0 * DEG, 40.0 * DEG));
        let back = dcm_to_ned_euler(&c);
        assert!((ned_euler_to_dcm(&back) - c).norm() < 1e-9, "{back:?}");

        // The same attitude in both conventions: PSINS (1°, −2°, yaw 30°) is a heading of 330°;
        // the NED heading agrees exactly in the level case and the tilts to first order.
        let psins = Vector3::new(1.0 * DEG, -2.0 * DEG, 30.0 * DEG);
        let ned = NedAngles::new(&euler_to_dcm(&psins), &Vector3::new(1e-3, 2e-3, 3e-3));
        assert!((ned.heading_deg - 330.0).abs() < 0.05, "{ned:?}");
        assert!((ned.pitch_deg - 1.0).abs() < 0.05 && (ned.roll_deg + 2.0).abs() < 0.05);
        let level = NedAngles::new(&euler_to_dcm(&Vector3::new(0.0, 0.0, 30.0 * DEG)), &psins);
        assert!((level.heading_deg - 330.0).abs() < 1e-12, "{level:?}");
        assert_eq!(
            ned.sigma_deg,
            [
                2e-3f64.to_degrees(),
                1e-3f64.to_degrees(),
                3e-3f64.to_degrees()
            ]
        );
        // q_b^ned is the rotation of the renamed DCM.
        let q = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
            ned.q_b_ned[0],
            ned.q_b_ned[1],
            ned.q_b_ned[2],
            ned.q_b_ned[3],
        ));
        let c = ned_euler_to_dcm(
            &Vector3::new(ned.roll_deg, ned.pitch_deg, ned.heading_deg).map(f64::to_radians),
        );
        assert!((q.to_rotation_matrix().matrix() - c).norm() < 1e-12);
    }

    /// The turn is the rotation about up times the matrix: pitch and roll kept, yaw moved by the
    /// angle, and `yaw_difference` tells the angle back.
    #[test]
    fn a_turn_about_up_moves_the_yaw_alone() {
        let c = euler_to_dcm(&Vector3::new(10.0 * DEG, -20.0 * DEG, 170.0 * DEG));
        for angle in [0.0, 1e-9, 0.3, -2.0, 20.0 * DEG] {
            let turned = turned_about_up(angle, &c);
            let want = Rotation3::from_axis_angle(&Vector3::z_axis(), angle).into_inner() * c;
            assert!((turned - want).norm() < 1e-15, "{angle}");
            let (a, b) = (dcm_to_euler(&turned), dcm_to_euler(&c));
            assert!((a.xy() - b.xy()).norm() < 1e-14);
            assert!((wrap_pi(a[2] - b[2]) - angle).abs() < 1e-14);
            assert!((yaw_difference(&turned, &c) - angle).abs() < 1e-14);
        }
    }

    #[test]
    fn misalignment_recovers_a_small_rotation() {
        let truth = euler_to_dcm(&Vector3::new(1.0 * DEG, -2.0 * DEG, 30.0 * DEG));
        let phi = Vector3::new(1e-4, -2e-4, 3e-4);
        let est = (Matrix3::identity() - skew(&phi)) * truth;
        assert!((misalignment(&est, &truth) - phi).norm() < 1e-6);
    }
}

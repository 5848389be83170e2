//! Body axes of an IMU as it is mounted and logged, and their conversion to the library's body
//! frame; the navigation frame an attitude is reported in.
//!
//! The library's body frame is Right-Forward-Up (RFU, PSINS's convention): x to starboard, y to the
//! bow, z up. Many IMUs and navigation systems use Forward-Right-Down (FRD, aerospace) or
//! Forward-Left-Up (FLU, robotics); a vector logged in those axes is permuted (and signs flipped)
//! into RFU before the alignment sees it. Each conversion is a proper rotation (determinant +1),
//! so angular rates and specific forces convert the same way, and exactly (no rounding: only
//! components swap and change sign).
//!
//! The library's navigation frame is East-North-Up (ENU); an attitude may also be reported in
//! North-East-Down (NED) for an FRD body, the aerospace pair ([`NavFrame`],
//! `crate::attitude::NedAngles`).

use nalgebra::{Matrix3, Vector3};

/// The axes in which an IMU's gyro and accelerometer triads are logged.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum BodyFrame {
    /// x right, y forward, z up: the library's own frame.
    #[default]
    Rfu,
    /// x forward, y right, z down.
    Frd,
    /// x forward, y left, z up.
    Flu,
}

/// A body-frame name that is not one of `rfu`, `frd`, `flu`.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown body frame {0:?} (expected rfu, frd or flu)")]
pub struct UnknownBodyFrame(pub String);

impl std::str::FromStr for BodyFrame {
    type Err = UnknownBodyFrame;

    fn from_str(s: &str) -> Result<BodyFrame, UnknownBodyFrame> {
        match s.to_ascii_lowercase().as_str() {
            "rfu" => Ok(BodyFrame::Rfu),
            "frd" => Ok(BodyFrame::Frd),
            "flu" => Ok(BodyFrame::Flu),
            _ => Err(UnknownBodyFrame(s.to_owned())),
        }
    }
}

impl BodyFrame {
    /// The frame's name as the flags spell it.
    pub fn as_str(self) -> &'static str {
        match self {
            BodyFrame::Rfu => "rfu",
            BodyFrame::Frd => "frd",
            BodyFrame::Flu => "flu",
        }
    }

    /// A vector given in this frame's axes, expressed in RFU axes.
    pub fn to_rfu(self, v: Vector3<f64>) -> Vector3<f64> {
        match self {
            BodyFrame::Rfu => v,
            // right = y, forward = x, up = −down.
            BodyFrame::Frd => Vector3::new(v.y, v.x, -v.z),
            // right = −left, forward = x, up = z.
            BodyFrame::Flu => Vector3::new(-v.y, v.x, v.z),
        }
    }

    /// A vector given in RFU axes, expressed in this frame's axes (the inverse of [`Self::to_rfu`]).
    pub fn from_rfu(self, v: Vector3<f64>) -> Vector3<f64> {
        match self {
            BodyFrame::Rfu => v,
            BodyFrame::Frd => Vector3::new(v.y, v.x, -v.z),
            BodyFrame::Flu => Vector3::new(v.y, -v.x, v.z),
        }
    }

    /// The direction cosine matrix C_frame^rfu of [`Self::to_rfu`] (`to_rfu(v) = C · v`).
    pub fn to_rfu_matrix(self) -> Matrix3<f64> {
        let mut c = Matrix3::zeros();
        for k in 0..3 {
            c.set_column(k, &self.to_rfu(Vector3::ith(k, 1.0)));
        }
        c
    }
}

/// The navigation frame an attitude is reported in, with the body frame that goes with it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum NavFrame {
    /// East-North-Up for an RFU body, PSINS Euler angles (pitch, roll, yaw, heading): the
    /// library's own convention (docs/alignment.md §1).
    #[default]
    Enu,
    /// North-East-Down for an FRD body, aerospace Euler angles C_b^n = Rz(heading)·Ry(pitch)·Rx(roll).
    Ned,
}

/// A navigation-frame name that is not one of `enu`, `ned`.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown navigation frame {0:?} (expected enu or ned)")]
pub struct UnknownNavFrame(pub String);

impl std::str::FromStr for NavFrame {
    type Err = UnknownNavFrame;

    fn from_str(s: &str) -> Result<NavFrame, UnknownNavFrame> {
        match s.to_ascii_lowercase().as_str() {
            "enu" => Ok(NavFrame::Enu),
            "ned" => Ok(NavFrame::Ned),
            _ => Err(UnknownNavFrame(s.to_owned())),
        }
    }
}

impl NavFrame {
    /// The frame's name as the flags spell it.
    pub fn as_str(self) -> &'static str {
        match self {
            NavFrame::Enu => "enu",
            NavFrame::Ned => "ned",
        }
    }
}

/// C_frd^ned from C_rfu^enu: the same rotation with both frames' axes renamed. The matrix that
/// takes ENU components to NED ones (north = y, east = x, down = −z) is the one that takes FRD
/// to RFU, T = C_frd^rfu, and it is its own inverse, so C_frd^ned = T · C_rfu^enu · T, exactly.
pub fn enu_to_ned(c_rfu_enu: &Matrix3<f64>) -> Matrix3<f64> {
    let t = BodyFrame::Frd.to_rfu_matrix();
    t * c_rfu_enu * t
}

/// C_rfu^enu from C_frd^ned, the inverse of [`enu_to_ned`] (the same renaming), exactly.
pub fn ned_to_enu(c_frd_ned: &Matrix3<f64>) -> Matrix3<f64> {
    enu_to_ned(c_frd_ned)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_frame_round_trips_and_names_the_axes_it_claims() {
        let v = Vector3::new(0.1, -2.0, 9.8);
        for frame in [BodyFrame::Rfu, BodyFrame::Frd, BodyFrame::Flu] {
            assert_eq!(frame.to_rfu(frame.from_rfu(v)), v, "{}", frame.as_str());
            assert_eq!(frame.as_str().parse::<BodyFrame>(), Ok(frame));
        }
        // Gravity's reaction (up) reads +z in RFU and FLU, −z in FRD; the bow is +y in RFU, +x else.
        let up_bow = Vector3::new(0.0, 1.0, 1.0);
        assert_eq!(
            BodyFrame::Frd.from_rfu(up_bow),
            Vector3::new(1.0, 0.0, -1.0)
        );
        assert_eq!(BodyFrame::Flu.from_rfu(up_bow), Vector3::new(1.0, 0.0, 1.0));
        // Starboard is +x in RFU, +y in FRD, −y in FLU.
        let starboard = Vector3::new(1.0, 0.0, 0.0);
        assert_eq!(
            BodyFrame::Frd.from_rfu(starboard),
            Vector3::new(0.0, 1.0, 0.0)
        );
        assert_eq!(
            BodyFrame::Flu.from_rfu(starboard),
            Vector3::new(0.0, -1.0, 0.0)
        );
        assert!("ned".parse::<BodyFrame>().is_err());
        for frame in [BodyFrame::Rfu, BodyFrame::Frd, BodyFrame::Flu] {
            assert_eq!(frame.to_rfu_matrix() * v, frame.to_rfu(v));
            assert_eq!(frame.to_rfu_matrix().determinant(), 1.0);
        }
    }

    #[test]
    fn enu_and_ned_rename_the_same_rotation() {
        for name in ["enu", "NED"] {
            let frame: NavFrame = name.parse().unwrap();
            assert_eq!(frame.as_str(), name.to_ascii_lowercase());
        }
        assert!("ecef".parse::<NavFrame>().is_err());
        // Level, bow to the north: the identity in both conventions.
        assert_eq!(enu_to_ned(&Matrix3::identity()), Matrix3::identity());
        // Bow to the east (heading 90°): RFU forward (y) is east (x); FRD forward (x) is east (y).
        let bow_east = Matrix3::new(0.0, 1.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, 1.0);
        let ned = enu_to_ned(&bow_east);
        assert_eq!(ned * Vector3::x(), Vector3::y());
        assert_eq!(ned_to_enu(&ned), bow_east);
        // A vector: the ENU components of a body vector, renamed, are the NED ones of the same
        // vector given in FRD.
        let c = Matrix3::new(0.6, -0.8, 0.0, 0.8, 0.6, 0.0, 0.0, 0.0, 1.0);
        let v_frd = Vector3::new(0.3, -1.0, 2.0);
        let v_enu = c * BodyFrame::Frd.to_rfu(v_frd);
        let v_ned = enu_to_ned(&c) * v_frd;
        assert_eq!(v_ned, Vector3::new(v_enu.y, v_enu.x, -v_enu.z));
    }
}

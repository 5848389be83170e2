//! Body axes of an IMU as it is mounted and logged, and their conversion to the library's body frame.
//!
//! The library's body frame is Right-Forward-Up (RFU, PSINS's convention): x to starboard, y to the
//! bow, z up. Many IMUs and navigation systems use Forward-Right-Down (FRD, aerospace) or
//! Forward-Left-Up (FLU, robotics); a vector logged in those axes is permuted (and signs flipped)
//! into RFU before the alignment sees it. Each conversion is a proper rotation (determinant +1),
//! so angular rates and specific forces convert the same way.

use nalgebra::Vector3;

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
    }
}

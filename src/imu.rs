//! The IMU sample the alignment consumes, and its validation.

use nalgebra::Vector3;

/// What a sample's gyro and accelerometer fields hold.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SampleKind {
    /// Angular rate ω_ib^b (rad/s) and specific force f^b (m/s²), taken as constant over the interval.
    Rate,
    /// Angle increment Δθ (rad) and velocity increment Δv (m/s) over the interval.
    Increment,
}

/// One IMU sample in the body frame (Right-Forward-Up).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImuSample {
    /// Sensor time at the END of the sample interval, s.
    pub t: f64,
    /// Sample interval, s.
    pub dt: f64,
    /// Whether `gyro`/`accel` are rates or increments.
    pub kind: SampleKind,
    /// Angular rate (rad/s) or angle increment (rad), body frame.
    pub gyro: Vector3<f64>,
    /// Specific force (m/s²) or velocity increment (m/s), body frame.
    pub accel: Vector3<f64>,
}

/// Why a sample cannot be used.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum SampleError {
    /// A field is NaN or infinite.
    #[error("non-finite value in field {0}")]
    NonFinite(&'static str),
    /// The sample interval is not positive.
    #[error("sample interval {0} s is not positive")]
    BadInterval(f64),
    /// The timestamp does not advance past the previous sample.
    #[error("timestamp {t} s does not advance past the previous {previous} s")]
    TimeNotIncreasing {
        /// This sample's time, s.
        t: f64,
        /// The previous sample's time, s.
        previous: f64,
    },
}

impl ImuSample {
    /// Angle and velocity increments over the interval (rad, m/s), body frame.
    pub fn increments(&self) -> (Vector3<f64>, Vector3<f64>) {
        match self.kind {
            SampleKind::Increment => (self.gyro, self.accel),
            SampleKind::Rate => (self.gyro * self.dt, self.accel * self.dt),
        }
    }

    /// Checks that every field is finite and the interval positive.
    pub fn validate(&self) -> Result<(), SampleError> {
        if !self.t.is_finite() {
            return Err(SampleError::NonFinite("t"));
        }
        if !self.dt.is_finite() {
            return Err(SampleError::NonFinite("dt"));
        }
        if self.gyro.iter().any(|v| !v.is_finite()) {
            return Err(SampleError::NonFinite("gyro"));
        }
        if self.accel.iter().any(|v| !v.is_finite()) {
            return Err(SampleError::NonFinite("accel"));
        }
        if self.dt <= 0.0 {
            return Err(SampleError::BadInterval(self.dt));
        }
        Ok(())
    }
}

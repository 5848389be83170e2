//! # sins-align
//!
//! Inertial-frame coarse alignment of a strapdown INS on a swaying base. The mathematics, its
//! conventions and where each equation lives in the code are in the repository's
//! `docs/alignment.md`; equation (eq. N) and section (§N) numbers in these docs refer to it.
//!
//! The library is pure: it takes IMU samples and returns attitude estimates, with no threads, no IPC and
//! no I/O in the maths, so the same code runs offline, in the daemon `alignd`, and in the benchmarks.
//!
//! - [`config`]: the one typed configuration (site, sensor, mechanisation, method, input);
//! - [`input`]: the input policy (validation, gaps, restarts) shared by the offline tool and the daemon;
//! - [`earth`]: constants, gravity, C_e^n, C_{i0}^n(t), closed forms f^{i0}, V^{i0}, P^{i0};
//! - [`attitude`]: the PSINS Euler convention, DCMs and quaternions;
//! - [`frames`]: the body axes an IMU is logged in (RFU, FRD, FLU) and their conversion to RFU;
//! - [`mechanisation`]: q_b^{b0}, V^{b0}, P^{b0} with coning and sculling;
//! - [`triad`]: the dual-vector solution;
//! - [`identification`]: parameter models, RLS and adaptive-KF axis filters, reconstruction;
//! - [`methods`]: `trad`, `rls`, `akf`, `oba`, `pkf` behind [`methods::Aligner`];
//! - [`sim`]: swaying-base trajectories, exact IMU increments, sensor errors, the public scenarios;
//! - [`limit`]: the theoretical accuracy limit;
//! - [`plausibility`]: whole-record checks (gravity magnitude and direction, attitude excursion) that
//!   name data in g or deg/s;
//! - [`ranges`]: the allowed range of every numeric input;
//! - [`session`]: one alignment over a stream of records (input policy, method, plausibility,
//!   lifecycle, restarts), as `sins-align align` and the Python package run it;
//! - [`io`]: the IMU, attitude and truth CSV formats and binary recordings.

pub mod attitude;
pub mod config;
pub mod earth;
pub mod evaluation;
pub mod frames;
pub mod identification;
pub mod imu;
pub mod input;
pub mod io;
pub mod lifecycle;
pub mod limit;
pub mod mechanisation;
pub mod methods;
pub mod plausibility;
pub mod ranges;
pub mod session;
pub mod sim;
pub mod triad;

pub use config::AlignmentConfig;
pub use imu::{ImuSample, SampleError, SampleKind};
pub use methods::{Aligner, Estimate, MethodConfig, DEFAULT_METHOD, METHODS};

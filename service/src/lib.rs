//! The `alignd` daemon as a library: `main.rs` parses the command line and wires these modules
//! together; tests and benches use them directly.
//!
//! - [`config`]: the one typed configuration (the alignment's sections, shared with the offline
//!   tool, and the daemon's own);
//! - [`pipeline`]: the stages and how they are threaded (run to completion, or one thread per
//!   stage with the axes on workers);
//! - [`ingest`]: `P/imu` in, judged by the library's input policy, `P/control` restarts;
//! - [`publish`]: answers on `P/attitude`, counters on `P/status`, the attitude recording;
//! - [`convert`]: the wire ↔ library conversions, one function each.

pub mod config;
pub mod convert;
pub mod ingest;
pub mod pipeline;
pub mod publish;

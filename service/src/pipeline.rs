//! The daemon's pipeline, in one place.
//!
//! ```text
//!            ┌────────┐     ┌───────────────┐     ┌──────┐     ┌───────┐     ┌─────────┐
//!  P/imu ──▶ │ ingest │ ──▶ │ mechanisation │ ──▶ │ axes │ ──▶ │ solve │ ──▶ │ publish │ ──▶ P/attitude
//!            └────────┘     └───────────────┘     └──────┘     └───────┘     └─────────┘ ──▶ P/status
//!  P/control ──┘ validate,    b0 epochs         inline, or with         C_b^n,     state, NaN
//!               count, gaps   (Mechanisation)   --parallel-axes and     σ          before the first
//!                                                a batch of epochs:                estimate, latency,
//!                                                ├─ axis 0 (this thread)           recording
//!                                                ├▶ axis 1 ┐ workers
//!                                                └▶ axis 2 ┘
//! ```
//!
//! The three method stages ([`Mechanise`], the axes, [`Solve`]) each implement one
//! [`Stage::step`]; the ingest stage hands its messages to an [`Inlet`] and the publish stage is
//! a [`Sink`]. Everything runs on the thread that owns the `P/imu` subscriber (the `P/attitude`
//! and `P/status` ports live there too): no thread hand-off between `P/imu` and `P/attitude`.
//! On a 2-vCPU machine each wake-up of a sleeping thread costs tens of µs, the arithmetic of a
//! sample a few µs (BENCHMARKS.md), so a hand-off per sample never pays.
//! - **by default, run to completion per sample**: the [`Inline`] inlet steps the three
//!   method stages and the publish step for each message as it is accepted; a busy-polling
//!   ingest (`--busy-poll`) answers without any futex wake-up;
//! - **with `--parallel-axes`, run to completion per batch where that pays**: while batches
//!   do not pay for the workers ([`FanOutCosts`]: the whole pipeline's time per message,
//!   straight on and in a batch, measured as the run goes; cheap axes, or a crowded machine
//!   where the workers wait for a core, make batches dearer), the [`Batched`] inlet takes each
//!   message straight on through every stage, by the default's own code, and times one in 16.
//!   When batches pay and a wake-up finds more than one message waiting, or a losing batch is
//!   due to be tried again and a wake-up finds a trial batch's worth waiting (a backlog), it
//!   collects what the ingest stage accepts in the next wake-up (everything waiting in
//!   `P/imu`, up to `queue_capacity` messages) and mechanises it; a batch of one epoch then
//!   goes on message by message, and a larger one is spread over the axes: this thread
//!   identifies axis 0 while two workers, each lent one axis's [`AxisStage`] with the batch's
//!   epochs, identify axes 1 and 2, and hand the stage and the snapshots back through
//!   lock-free bounded crossbeam channels (a waiting thread spins briefly before it parks).
//!   One hand-off per batch, not per sample. The workers are started when the first batch is
//!   collected: a paced stream (one message per wake-up) never collects one, never starts
//!   them and runs the default's code.
//!
//! Three kinds of message flow through every stage, in order ([`Msg`]): one per accepted IMU
//! sample (so every accepted sample gets exactly one attitude answer), restart markers (each
//! stage resets its part of the method when the marker passes, so all stages restart at the
//! same sample) and counter snapshots (the publish stage turns each into one `P/status`, with
//! the pipeline's [`Load`]: per stage the latest and the peak batch, so an operator sees a
//! pipeline falling behind). Nothing is dropped inside the daemon: a batch is bounded, and
//! while it is processed the samples wait in `P/imu` (whose safe overflow drops the oldest
//! when even that fills; the ingest stage counts them from the sequence gaps).
//!
//! The three method stages run exactly the code of [`Stages::push`](sins_align::Aligner::push)
//! followed by [`estimate`](sins_align::Aligner::estimate) (mechanisation, then each axis, then
//! the solver), so the daemon's numbers are bit-identical to the offline tool's on the same
//! samples, per sample or per batch, inline or on the workers (see the tests below).
//!
//! The pipeline ends when the ingest stage ends (SIGINT/SIGTERM): the last batch is processed
//! (everything the ingest stage accepted is published when it returns), and the sink publishes
//! a final status.

use std::thread;
use std::time::{Duration, Instant};

use crossbeam::channel::{bounded, Receiver, Sender};
use sins_align::identification::AxisSnapshot;
use sins_align::mechanisation::{Epoch, Mechanisation};
use sins_align::methods::{lockstep, AxisStage, Solver, Stages};
use sins_align::plausibility::{Finding, Monitor};
use sins_align::{AlignmentConfig, Estimate, ImuSample};
use tracing::warn;

use sins_align::input::{Counters, RestartCause};

/// What flows between two stages.
#[derive(Debug, Clone)]
pub enum Msg<T> {
    /// One accepted IMU sample, at the stage's level of processing.
    Sample(T),
    /// Restart the alignment before the next sample.
    Restart(RestartCause),
    /// The ingest counters at this point of the stream.
    Status(Counters),
}

/// The identity of an IMU sample on the wire, echoed in its attitude answer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SampleId {
    /// The sample's `seq`.
    pub seq: u64,
    /// The sample's `t_ns`.
    pub t_ns: u64,
    /// The sample's `send_ns` (publisher's `CLOCK_MONOTONIC`).
    pub send_ns: u64,
}

/// Ingest → mechanisation.
#[derive(Debug, Clone)]
pub struct Accepted {
    /// Wire identity.
    pub id: SampleId,
    /// The validated library sample (`t = t_ns / 1e9` s).
    pub sample: ImuSample,
}

/// Mechanisation → axes.
#[derive(Debug, Clone)]
pub struct Mechanised {
    id: SampleId,
    elapsed_s: f64,
    /// `None` while a multi-sub-sample update is incomplete.
    epoch: Option<Epoch>,
    /// The plausibility monitor's finding, on the sample where it was made.
    finding: Option<Finding>,
}

/// Axes → solve.
#[derive(Debug, Clone)]
pub struct Identified {
    id: SampleId,
    elapsed_s: f64,
    epoch: Option<Epoch>,
    axes: Option<[AxisSnapshot; 3]>,
    finding: Option<Finding>,
}

/// Solve → publish: the answer to one IMU sample.
#[derive(Debug, Clone)]
pub struct Solved {
    /// Wire identity of the IMU sample.
    pub id: SampleId,
    /// Time since the start of the first sample of the current alignment, s.
    pub elapsed_s: f64,
    /// The current estimate, `None` before the first one (start time) or right after a restart.
    pub estimate: Option<Estimate>,
    /// The data stopped making physical sense at this sample (`sins_align::plausibility`).
    pub finding: Option<Finding>,
}

/// Into the pipeline.
pub type Input = Msg<Accepted>;
/// Out of the pipeline.
pub type Output = Msg<Solved>;

/// The next stage has ended; the stage that sees this ends too. Not a root cause by itself.
#[derive(Debug, thiserror::Error)]
#[error("the next pipeline stage has ended")]
pub struct Disconnected;

/// The method, buildable again for every restart.
#[derive(Debug, Clone)]
pub struct Method {
    /// The alignment's configuration (site, sensor, mechanisation, method).
    pub config: AlignmentConfig,
}

impl Method {
    fn build(&self) -> anyhow::Result<Stages> {
        Ok(self.config.build()?)
    }
}

/// Pipeline settings.
#[derive(Debug, Clone)]
pub struct Settings {
    /// The method.
    pub method: Method,
    /// Run to completion per batch, a backlog's axes spread over two workers when that pays, the
    /// sink flushed at the end of every batch.
    pub parallel_axes: bool,
    /// Most messages in one batch (at least 1).
    pub queue_capacity: usize,
}

/// Where the ingest stage puts what it accepts, in order: an [`Inline`] runner (by default) or
/// a [`Batched`] one (`--parallel-axes`), both on the caller's thread.
pub trait Inlet {
    /// Passes one message on; [`Disconnected`] once the pipeline behind it has ended.
    fn send(&mut self, msg: Input) -> Result<(), Disconnected>;
    /// The ingest stage has taken everything waiting: process what was sent.
    fn flush(&mut self) -> Result<(), Disconnected>;
}

impl<I: Inlet + ?Sized> Inlet for &mut I {
    fn send(&mut self, msg: Input) -> Result<(), Disconnected> {
        (**self).send(msg)
    }

    fn flush(&mut self) -> Result<(), Disconnected> {
        (**self).flush()
    }
}

/// The last stage (publish), as the pipeline drives it.
pub trait Sink {
    /// Handles one output; an error ends the pipeline.
    fn put(&mut self, msg: Output) -> anyhow::Result<()>;
    /// The pipeline's load, given before each [`Msg::Status`].
    fn load(&mut self, load: &Load);
    /// The end of a batch (everything taken in one wake-up, or a full batch): what the sink
    /// held back for it goes out now. Nothing by default.
    fn flush(&mut self) -> anyhow::Result<()> {
        Ok(())
    }
    /// After the last output (not after a failed [`put`](Sink::put)).
    fn finish(self) -> anyhow::Result<()>;
}

/// The stages, in the order of [`Load::stages`].
pub const STAGES: [&str; 5] = ["ingest", "mechanisation", "axes", "solve", "publish"];

/// How much one stage took at a time.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct StageLoad {
    /// Messages waiting for the stage when it took its latest batch.
    pub queue: u32,
    /// The most messages ever waiting.
    pub queue_peak: u32,
    /// Messages (for the axes: epochs) in its latest batch.
    pub batch: u32,
    /// The largest batch.
    pub batch_peak: u32,
}

impl StageLoad {
    fn took(&mut self, queue: usize, batch: usize) {
        let (queue, batch) = (saturate(queue), saturate(batch));
        self.queue = queue;
        self.queue_peak = self.queue_peak.max(queue);
        self.batch = batch;
        self.batch_peak = self.batch_peak.max(batch);
    }
}

fn saturate(n: usize) -> u32 {
    u32::try_from(n).unwrap_or(u32::MAX)
}

/// The pipeline's load per stage ([`STAGES`]): with run to completion per sample every batch
/// is one message; a batch (and the queue behind the ingest stage) that grows means the
/// pipeline is falling behind its input.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Load {
    /// Per stage, in the order of [`STAGES`].
    pub stages: [StageLoad; 5],
}

/// Runs the pipeline until `source` returns and everything it sent has left the sink.
///
/// `open_sink` is called on the thread that then feeds the sink, since the IPC ports are
/// `!Send`. One thread (`alignd-ingest`) opens the sink, then runs `source` with an [`Inline`]
/// inlet or, with `parallel_axes`, a [`Batched`] one, which starts its two axis workers
/// (`alignd-axis1`, `alignd-axis2`) when it first spreads a batch. Returns the first failure
/// that is not just a consequence of another stage ending; the others are logged.
pub fn run<Src, Open, K>(settings: &Settings, source: Src, open_sink: Open) -> anyhow::Result<()>
where
    Src: FnOnce(&mut dyn Inlet) -> anyhow::Result<()> + Send,
    Open: FnOnce() -> anyhow::Result<K> + Send,
    K: Sink,
{
    let method = &settings.method;
    let capacity = settings.queue_capacity.max(1);
    let parallel = settings.parallel_axes;
    let results = thread::scope(|scope| {
        let spawned = thread::Builder::new()
            .name("alignd-ingest".to_owned())
            .spawn_scoped(scope, move || {
                if parallel {
                    run_batched(method, capacity, source, open_sink)
                } else {
                    run_inline(method, source, open_sink)
                }
            });
        match spawned {
            Ok(handle) => handle.join().unwrap_or_else(|_| {
                vec![("ingest", Err(anyhow::anyhow!("the ingest thread panicked")))]
            }),
            Err(e) => vec![(
                "spawn",
                Err(anyhow::anyhow!("cannot start a pipeline thread: {e}")),
            )],
        }
    });
    let mut first = None;
    for (stage, result) in results {
        match result {
            Ok(()) => {}
            Err(e) if e.is::<Disconnected>() => {}
            Err(e) if first.is_none() => first = Some(e.context(format!("{stage} stage"))),
            Err(e) => warn!("{stage} stage also failed: {e:#}"),
        }
    }
    first.map_or(Ok(()), Err)
}

/// Each part's result by stage name, the failure that ended it first.
type Results = Vec<(&'static str, anyhow::Result<()>)>;

/// The default pipeline on the calling thread: opens the sink, then feeds `source`'s messages
/// through [`Inline`].
fn run_inline<Src, Open, K>(method: &Method, source: Src, open_sink: Open) -> Results
where
    Src: FnOnce(&mut dyn Inlet) -> anyhow::Result<()>,
    Open: FnOnce() -> anyhow::Result<K>,
    K: Sink,
{
    let sink = match open_sink() {
        Ok(sink) => sink,
        Err(e) => return vec![("publish", Err(e))],
    };
    let mut inline = match Inline::new(method, sink) {
        Ok(inline) => inline,
        Err(e) => return vec![("alignment", Err(e))],
    };
    let source_result = source(&mut inline);
    let Inline { sink, failure, .. } = inline;
    finish(sink, failure, source_result)
}

/// `--parallel-axes` on the calling thread: opens the sink, then feeds `source`'s messages
/// through [`Batched`], whose last batch is processed when `source` returns.
fn run_batched<Src, Open, K>(
    method: &Method,
    capacity: usize,
    source: Src,
    open_sink: Open,
) -> Results
where
    Src: FnOnce(&mut dyn Inlet) -> anyhow::Result<()>,
    Open: FnOnce() -> anyhow::Result<K>,
    K: Sink,
{
    let sink = match open_sink() {
        Ok(sink) => sink,
        Err(e) => return vec![("publish", Err(e))],
    };
    let mut batched = match Batched::new(method, capacity, sink) {
        Ok(batched) => batched,
        Err(e) => return vec![("alignment", Err(e))],
    };
    let source_result = source(&mut batched).and_then(|()| Ok(batched.flush()?));
    let Batched { sink, failure, .. } = batched;
    finish(sink, failure, source_result)
}

/// The results of a run that ended with `failure` (if any) in the method stages or the sink.
fn finish<K: Sink>(
    sink: K,
    failure: Option<(&'static str, anyhow::Error)>,
    source_result: anyhow::Result<()>,
) -> Results {
    let mut results = Vec::with_capacity(3);
    let finish = match failure {
        Some((stage, e)) => {
            results.push((stage, Err(e)));
            // A failed sink is not finished; after a failed method stage the sink still
            // publishes the final status and closes its recording.
            stage != "publish"
        }
        None => true,
    };
    results.push(("ingest", source_result));
    if finish {
        results.push(("publish", sink.finish()));
    }
    results
}

/// The default pipeline's inlet: the three method stages and the sink, run to completion on the
/// caller's thread for each message: no thread hand-off between `P/imu` and `P/attitude`.
pub struct Inline<K> {
    stages: Box<InlineStages>,
    sink: K,
    load: Load,
    /// The stage (`alignment` or `publish`) that failed and its error; every later
    /// [`send`](Inlet::send) is [`Disconnected`].
    failure: Option<Failure>,
}

/// The stage (`alignment` or `publish`) that failed, and its error.
type Failure = (&'static str, anyhow::Error);

/// Mechanisation, inline axes and solve, composed.
struct InlineStages {
    mechanise: Mechanise,
    axes: InlineAxes,
    solve: Solve,
}

impl InlineStages {
    fn new(method: &Method) -> anyhow::Result<InlineStages> {
        Ok(InlineStages {
            mechanise: Mechanise::new(method)?,
            axes: InlineAxes::new(method)?,
            solve: Solve::new(method)?,
        })
    }

    /// One message through every stage to `sink`, run to completion.
    fn send<K: Sink>(&mut self, msg: Input, sink: &mut K, load: &Load) -> Result<(), Failure> {
        let InlineStages {
            mechanise,
            axes,
            solve,
        } = self;
        let mut out = Downstream::new(sink, load);
        let stepped = mechanise.step(msg, &mut |m| out.identify(axes, solve, m));
        stepped.map_err(|e| out.failure(e))
    }

    /// One mechanised message through the inline axes and the solve to `sink`.
    fn onward<K: Sink>(
        &mut self,
        msg: Msg<Mechanised>,
        sink: &mut K,
        load: &Load,
    ) -> Result<(), Failure> {
        let mut out = Downstream::new(sink, load);
        let stepped = out.identify(&mut self.axes, &mut self.solve, msg);
        stepped.map_err(|e| out.failure(e))
    }

    /// One identified message through the solve to `sink`.
    fn publish<K: Sink>(
        &mut self,
        msg: Msg<Identified>,
        sink: &mut K,
        load: &Load,
    ) -> Result<(), Failure> {
        let mut out = Downstream::new(sink, load);
        let stepped = out.solve(&mut self.solve, msg);
        stepped.map_err(|e| out.failure(e))
    }
}

/// The stages after mechanisation, chained to the sink, and whether the sink is what failed.
struct Downstream<'a, K> {
    sink: &'a mut K,
    load: &'a Load,
    sink_failed: bool,
}

impl<'a, K: Sink> Downstream<'a, K> {
    fn new(sink: &'a mut K, load: &'a Load) -> Self {
        Downstream {
            sink,
            load,
            sink_failed: false,
        }
    }

    /// One mechanised message through `axes` and `solve` to the sink.
    fn identify(
        &mut self,
        axes: &mut InlineAxes,
        solve: &mut Solve,
        msg: Msg<Mechanised>,
    ) -> anyhow::Result<()> {
        axes.step(msg, &mut |i| self.solve(solve, i))
    }

    /// One identified message through `solve` to the sink.
    fn solve(&mut self, solve: &mut Solve, msg: Msg<Identified>) -> anyhow::Result<()> {
        solve.step(msg, &mut |o| self.put(o))
    }

    /// Hands one output to the sink (a status with the pipeline's load).
    fn put(&mut self, o: Output) -> anyhow::Result<()> {
        if matches!(o, Msg::Status(_)) {
            self.sink.load(self.load);
        }
        self.sink.put(o).inspect_err(|_| self.sink_failed = true)
    }

    /// The failing stage of `e`: `publish` if the sink failed, else `alignment`.
    fn failure(&self, e: anyhow::Error) -> Failure {
        (
            if self.sink_failed {
                "publish"
            } else {
                "alignment"
            },
            e,
        )
    }
}

impl<K: Sink> Inline<K> {
    fn new(method: &Method, sink: K) -> anyhow::Result<Inline<K>> {
        let mut load = Load::default();
        for stage in &mut load.stages {
            stage.took(1, 1);
        }
        Ok(Inline {
            stages: Box::new(InlineStages::new(method)?),
            sink,
            load,
            failure: None,
        })
    }
}

impl<K: Sink> Inlet for Inline<K> {
    fn send(&mut self, msg: Input) -> Result<(), Disconnected> {
        if self.failure.is_some() {
            return Err(Disconnected);
        }
        self.stages
            .send(msg, &mut self.sink, &self.load)
            .map_err(|failure| {
                self.failure = Some(failure);
                Disconnected
            })
    }

    fn flush(&mut self) -> Result<(), Disconnected> {
        if self.failure.is_some() {
            return Err(Disconnected);
        }
        flush_sink(&mut self.sink, &mut self.failure)
    }
}

/// Flushes `sink` at the end of a batch; its error becomes the pipeline's `failure` (in the
/// publish stage).
fn flush_sink<K: Sink>(sink: &mut K, failure: &mut Option<Failure>) -> Result<(), Disconnected> {
    sink.flush().map_err(|e| {
        *failure = Some(("publish", e));
        Disconnected
    })
}

/// The `--parallel-axes` inlet. While batches do not pay for the workers ([`FanOutCosts`]),
/// each message goes straight on through every stage, exactly as by default. Otherwise it
/// collects what the ingest stage accepted in one wake-up (at most `capacity` messages) and
/// takes the batch through mechanisation, the axes (axes 1 and 2 on the workers when the
/// batch has more than one epoch), the solve and the sink, on the caller's thread. The
/// workers are started when the first batch is collected: a stream that never has a backlog
/// never starts them.
pub struct Batched<K> {
    stages: Box<InlineStages>,
    workers: Workers,
    costs: FanOutCosts,
    sink: K,
    capacity: usize,
    pending: Vec<Input>,
    /// Whether messages are collected into `pending` (as [`FanOutCosts`] judged at the end of
    /// the last batch) or go straight on, one by one.
    collecting: bool,
    /// Messages that went straight on since the end of the last batch.
    streamed: usize,
    /// Messages the ingest stage passed on since its last wake-up ended (its flush), however
    /// many batches they made: the backlog it found.
    taken: usize,
    /// Messages collected into the batch processed at the end of the last batch.
    collected: usize,
    load: Load,
    /// As [`Inline::failure`].
    failure: Option<Failure>,
}

impl<K: Sink> Batched<K> {
    fn new(method: &Method, capacity: usize, sink: K) -> anyhow::Result<Batched<K>> {
        Ok(Batched {
            stages: Box::new(InlineStages::new(method)?),
            workers: Workers::NotStarted,
            costs: FanOutCosts::new(Instant::now(), capacity.min(TRIAL_BATCH)),
            sink,
            capacity,
            pending: Vec::with_capacity(capacity),
            collecting: false,
            streamed: 0,
            taken: 0,
            collected: 0,
            load: Load::default(),
            failure: None,
        })
    }

    /// One message straight through every stage, as the default pipeline takes it; one in
    /// [`TIMED_EVERY`] timed for [`FanOutCosts`].
    fn straight_on(&mut self, msg: Input) -> Result<(), Failure> {
        self.streamed += 1;
        let start = self.costs.time_this().then(Instant::now);
        self.stages.send(msg, &mut self.sink, &self.load)?;
        if let Some(start) = start {
            self.costs.straight(start.elapsed());
        }
        Ok(())
    }

    /// The pending batch through every stage, timed for [`FanOutCosts`] when its epochs went
    /// to the workers.
    fn process(&mut self) -> Result<(), Failure> {
        let start = Instant::now();
        // The pending vector is kept for the next batch (no allocation per batch).
        let mut batch = std::mem::take(&mut self.pending);
        let n = batch.len();
        self.collected = n;
        self.load.stages[1].took(n, n);
        let alignment = |e| ("alignment", e);
        let mut mechanised = Vec::with_capacity(n);
        for msg in batch.drain(..) {
            self.stages
                .mechanise
                .step(msg, &mut |m| {
                    mechanised.push(m);
                    Ok(())
                })
                .map_err(alignment)?;
        }
        self.pending = batch;
        let epochs = mechanised
            .iter()
            .filter(|m| matches!(m, Msg::Sample(Mechanised { epoch: Some(_), .. })))
            .count();
        self.load.stages[2].took(epochs, epochs);
        let [.., solve, publish] = &mut self.load.stages;
        solve.took(mechanised.len(), mechanised.len());
        publish.took(mechanised.len(), mechanised.len());
        let workers = match (&self.workers, epochs) {
            (Workers::Running(workers), 2..) => Some(workers),
            // Nothing to spread (the backlog has gone): on through the inline axes.
            _ => None,
        };
        let Some(workers) = workers else {
            for msg in mechanised {
                self.stages.onward(msg, &mut self.sink, &self.load)?;
            }
            if !self.costs.pays() {
                // A trial that could not be spread: the next one after the gap, as after a loss
                // (else a backlog of one epoch per batch would be collected for ever).
                self.costs.postpone(Instant::now());
            }
            return Ok(());
        };
        let identified = workers
            .identify(&mut self.stages.axes, mechanised)
            .map_err(alignment)?;
        for msg in identified {
            self.stages.publish(msg, &mut self.sink, &self.load)?;
        }
        let now = Instant::now();
        self.costs.fanned(n, now - start, now);
        Ok(())
    }

    /// The end of a batch: the full one collected in [`send`](Inlet::send), or what the ingest
    /// stage passed on in its wake-up ([`flush`](Inlet::flush)). Processes what was collected,
    /// counts what went straight on, judges whether to collect the next messages, and flushes
    /// the sink.
    fn end_batch(&mut self) -> Result<(), Disconnected> {
        if self.failure.is_some() {
            return Err(Disconnected);
        }
        if !self.pending.is_empty() {
            self.process().map_err(|failure| {
                self.failure = Some(failure);
                Disconnected
            })?;
        }
        // What went straight on since the last batch counts as one inline batch.
        let streamed = std::mem::take(&mut self.streamed);
        if streamed > 0 {
            for stage in &mut self.load.stages[1..] {
                stage.took(streamed, streamed);
            }
        }
        // How much was waiting: the messages of this wake-up, or of the batch it ended.
        let backlog = streamed + std::mem::take(&mut self.collected);
        self.collecting = self.costs.collect(backlog, Instant::now) && self.workers.start();
        flush_sink(&mut self.sink, &mut self.failure)
    }
}

impl<K: Sink> Inlet for Batched<K> {
    fn send(&mut self, msg: Input) -> Result<(), Disconnected> {
        if self.failure.is_some() {
            return Err(Disconnected);
        }
        self.taken += 1;
        if !self.collecting {
            return self.straight_on(msg).map_err(|failure| {
                self.failure = Some(failure);
                Disconnected
            });
        }
        self.pending.push(msg);
        // A trial batch is small: enough to measure, little to lose.
        let limit = if self.costs.pays() {
            self.capacity
        } else {
            self.costs.trial_batch
        };
        if self.pending.len() >= limit {
            self.end_batch()?;
        }
        Ok(())
    }

    fn flush(&mut self) -> Result<(), Disconnected> {
        self.end_batch()?;
        // The wake-up has ended: what the ingest stage took in it is the backlog it found.
        let taken = std::mem::take(&mut self.taken);
        if taken > 0 {
            self.load.stages[0].took(taken, taken);
        }
        Ok(())
    }
}

/// One message in this many that goes straight on through [`Batched`] is timed.
const TIMED_EVERY: usize = 16;

/// One axis's identification lent to a worker with a batch of epochs, and what comes back.
type AxisJob = (AxisStage, Vec<Epoch>);
type AxisDone = (AxisStage, Vec<Option<AxisSnapshot>>);

/// The axis workers of [`Batched`], started when the first batch is collected.
enum Workers {
    /// No batch has been collected yet.
    NotStarted,
    /// Started.
    Running(AxisWorkers),
    /// They could not be started: the axes stay on the ingest thread, no batch is collected.
    Unavailable,
}

impl Workers {
    /// Whether the workers run, started now if they were not yet (outside any timed batch).
    fn start(&mut self) -> bool {
        if let Workers::NotStarted = self {
            *self = match AxisWorkers::spawn() {
                Ok(workers) => Workers::Running(workers),
                Err(e) => {
                    warn!("{e:#}: every message goes straight on, batches are not tried again");
                    Workers::Unavailable
                }
            };
        }
        matches!(self, Workers::Running(_))
    }
}

/// The two workers that identify axes 1 and 2 of a batch.
struct AxisWorkers {
    jobs: Vec<Sender<AxisJob>>,
    done: Vec<Receiver<AxisDone>>,
    /// Joined when this is dropped, after both channels closed.
    threads: Vec<thread::JoinHandle<()>>,
}

impl Drop for AxisWorkers {
    /// Closes the channels (a worker waiting for a job or to hand one back then ends) and joins
    /// the workers, so none outlives the pipeline; a worker that panicked is logged.
    fn drop(&mut self) {
        self.jobs.clear();
        self.done.clear();
        for (axis, worker) in (1..).zip(self.threads.drain(..)) {
            if worker.join().is_err() {
                warn!("the worker of axis {axis} panicked");
            }
        }
    }
}

impl AxisWorkers {
    /// Starts the workers (`alignd-axis1`, `alignd-axis2`); each ends, and is joined, when this
    /// is dropped (its channels close).
    fn spawn() -> anyhow::Result<AxisWorkers> {
        let mut workers = AxisWorkers {
            jobs: Vec::with_capacity(2),
            done: Vec::with_capacity(2),
            threads: Vec::with_capacity(2),
        };
        for axis in 1..=2 {
            let (job_tx, job_rx) = bounded::<AxisJob>(1);
            let (done_tx, done_rx) = bounded::<AxisDone>(1);
            let worker = thread::Builder::new()
                .name(format!("alignd-axis{axis}"))
                .spawn(move || {
                    for (mut stage, epochs) in job_rx {
                        let snapshots = epochs.iter().map(|e| stage.update(e)).collect();
                        if done_tx.send((stage, snapshots)).is_err() {
                            return;
                        }
                    }
                })
                .map_err(|e| anyhow::anyhow!("cannot start an axis worker: {e}"))?;
            workers.jobs.push(job_tx);
            workers.done.push(done_rx);
            workers.threads.push(worker);
        }
        Ok(workers)
    }

    /// One batch through `axes`, in order, axes 1 and 2 on the workers; the samples between
    /// two markers are identified together.
    fn identify(
        &self,
        axes: &mut InlineAxes,
        batch: Vec<Msg<Mechanised>>,
    ) -> anyhow::Result<Vec<Msg<Identified>>> {
        let mut out = Vec::with_capacity(batch.len());
        let mut run = Vec::with_capacity(batch.len());
        for msg in batch {
            match msg {
                Msg::Sample(m) => run.push(m),
                Msg::Restart(cause) => {
                    self.run(axes, &mut run, &mut out)?;
                    axes.restart()?;
                    out.push(Msg::Restart(cause));
                }
                Msg::Status(counters) => {
                    self.run(axes, &mut run, &mut out)?;
                    out.push(Msg::Status(counters));
                }
            }
        }
        self.run(axes, &mut run, &mut out)?;
        Ok(out)
    }

    /// The samples of `run` (no marker between them), drained into `out`; a run of more than
    /// one epoch is spread over the workers.
    fn run(
        &self,
        axes: &mut InlineAxes,
        run: &mut Vec<Mechanised>,
        out: &mut Vec<Msg<Identified>>,
    ) -> anyhow::Result<()> {
        let epochs: Vec<Epoch> = run.iter().filter_map(|m| m.epoch).collect();
        let snapshots = match axes.axes.take() {
            Some(stages) if epochs.len() > 1 => {
                let [mut a0, a1, a2] = stages;
                // A worker only ends early by panicking (its channels stay open while `self`
                // lives).
                let ended = |axis| anyhow::anyhow!("the worker of axis {axis} has ended");
                self.jobs[0]
                    .send((a1, epochs.clone()))
                    .map_err(|_| ended(1))?;
                self.jobs[1]
                    .send((a2, epochs.clone()))
                    .map_err(|_| ended(2))?;
                let s0: Vec<_> = epochs.iter().map(|e| a0.update(e)).collect();
                let (a1, s1) = self.done[0].recv().map_err(|_| ended(1))?;
                let (a2, s2) = self.done[1].recv().map_err(|_| ended(2))?;
                axes.axes = Some([a0, a1, a2]);
                (0..epochs.len())
                    .map(|k| lockstep([s0[k], s1[k], s2[k]]))
                    .collect()
            }
            Some(mut a) => {
                let snaps = epochs
                    .iter()
                    .map(|e| lockstep([a[0].update(e), a[1].update(e), a[2].update(e)]))
                    .collect();
                axes.axes = Some(a);
                snaps
            }
            None => vec![None; epochs.len()],
        };
        let mut snapshots = snapshots.into_iter();
        for m in run.drain(..) {
            let axes = match m.epoch {
                Some(_) => snapshots.next().flatten(),
                None => None,
            };
            out.push(Msg::Sample(identified(m, axes)));
        }
        Ok(())
    }
}

/// Whether batches pay for the workers, judged from what the whole pipeline takes per message
/// on this machine as the run goes: straight on (one message in [`TIMED_EVERY`] timed) and
/// in a batch spread over the workers (each such batch timed, mechanisation to sink). Cheap
/// axes, or a crowded machine where the workers wait for a core, make the batch dearer. A
/// batch is first tried [`MIN_TRIAL_GAP`] into the run; one that did not pay is tried again
/// only after a gap of time that doubles after each loss, up to [`MAX_TRIAL_GAP`]. So a losing
/// trial (a few ms at worst, on a crowded machine) costs well under 1 % of the time, and a
/// machine that frees up is noticed within the gap. A trial is due only after a wake-up that
/// had a trial batch's worth of messages waiting (a backlog), and only the straight-on
/// messages of the wake-up after such a one are timed, so a trial is compared with the
/// straight-on cost under the same backlog; batches that pay are collected only while more
/// than one message waits per wake-up. A paced stream (one message per wake-up) always goes
/// straight on and reads no clock for it.
#[derive(Debug, Clone, Copy)]
struct FanOutCosts {
    /// Straight-on time per message, ns (running mean); 0 until measured.
    straight_ns: f64,
    /// The last spread batch's time per message, ns; infinite until one was tried.
    batched_ns: f64,
    /// Messages seen straight on while timing (for [`TIMED_EVERY`]).
    seen: usize,
    /// Whether the last wake-up had a trial batch's worth waiting: this one's straight-on
    /// messages are timed.
    timing: bool,
    /// When the next batch may be tried.
    next_trial: Instant,
    /// The gap after the next losing trial.
    gap: Duration,
    /// Messages in a trial batch (at least 2: a batch of one has nothing to spread).
    trial_batch: usize,
}

impl FanOutCosts {
    /// Costs unknown, the first trial [`MIN_TRIAL_GAP`] after `now`, of `trial_batch`
    /// messages.
    fn new(now: Instant, trial_batch: usize) -> FanOutCosts {
        FanOutCosts {
            straight_ns: 0.0,
            batched_ns: f64::INFINITY,
            seen: 0,
            timing: false,
            next_trial: now + MIN_TRIAL_GAP,
            gap: MIN_TRIAL_GAP,
            trial_batch: trial_batch.max(2),
        }
    }
}

/// Messages in a batch that tries whether batches pay (at most the capacity): enough that the
/// two hand-offs are spread over a few hundred µs of work.
const TRIAL_BATCH: usize = 256;

/// Weight of the newest measurement in [`FanOutCosts`]' running mean.
const COST_WEIGHT: f64 = 0.125;
/// Time before the first trial of a batch, and after the first losing one.
const MIN_TRIAL_GAP: Duration = Duration::from_secs(1);
/// The longest gap between two trials.
const MAX_TRIAL_GAP: Duration = Duration::from_secs(64);

impl FanOutCosts {
    /// Whether the next straight-on message is to be timed.
    fn time_this(&mut self) -> bool {
        if !self.timing {
            return false;
        }
        let timed = self.seen.is_multiple_of(TIMED_EVERY);
        self.seen += 1;
        timed
    }

    /// One straight-on message took `elapsed`.
    fn straight(&mut self, elapsed: Duration) {
        let ns = elapsed.as_nanos() as f64;
        self.straight_ns = if self.straight_ns == 0.0 {
            ns
        } else {
            // A timed message that was preempted (ms, against µs) is not the pipeline's cost:
            // one reading may at most double its share of the mean, so a crowded moment cannot
            // make batches look cheap for the rest of the run.
            let ns = ns.min(2.0 * self.straight_ns);
            self.straight_ns + COST_WEIGHT * (ns - self.straight_ns)
        };
    }

    /// A batch of `messages` spread over the workers took `elapsed`, ending at `now`.
    fn fanned(&mut self, messages: usize, elapsed: Duration, now: Instant) {
        self.batched_ns = elapsed.as_nanos() as f64 / messages.max(1) as f64;
        if self.pays() {
            self.gap = MIN_TRIAL_GAP;
        } else {
            self.next_trial = now + self.gap;
            self.gap = (self.gap * 2).min(MAX_TRIAL_GAP);
        }
    }

    /// A collected trial batch could not be spread (fewer than two epochs, or no workers): the
    /// next trial waits for the current gap from `now`, which a measured loss would also impose.
    fn postpone(&mut self, now: Instant) {
        self.next_trial = now + self.gap;
    }

    /// Whether the last spread batch took less per message than going straight on.
    fn pays(&self) -> bool {
        self.batched_ns < self.straight_ns
    }

    /// After a wake-up that found `backlog` messages waiting: whether to collect the next
    /// wake-up's messages into a batch (the straight-on cost is known, and either the last
    /// batch paid and more than one message waited, or a trial batch's worth waited and the
    /// gap after the last losing trial has passed at `now()`, read only then); and whether to
    /// time its straight-on messages (a trial batch's worth waited).
    fn collect(&mut self, backlog: usize, now: impl FnOnce() -> Instant) -> bool {
        self.timing = backlog >= self.trial_batch;
        if self.straight_ns == 0.0 {
            false
        } else if self.pays() {
            backlog > 1
        } else {
            backlog >= self.trial_batch && now() >= self.next_trial
        }
    }
}

/// One method stage: turns each incoming message into the next stage's messages, in order.
trait Stage {
    /// What comes in.
    type In;
    /// What goes out.
    type Out;
    /// Handles one message, passing what it produces to `emit` (usually one message).
    fn step(
        &mut self,
        msg: Msg<Self::In>,
        emit: &mut dyn FnMut(Msg<Self::Out>) -> anyhow::Result<()>,
    ) -> anyhow::Result<()>;
}

/// Mechanisation stage: IMU samples → b0 epochs, watched by the plausibility monitor.
struct Mechanise {
    method: Method,
    mech: Mechanisation,
    monitor: Option<Monitor>,
}

impl Mechanise {
    fn new(method: &Method) -> anyhow::Result<Mechanise> {
        let stages = method.build()?;
        Ok(Mechanise {
            method: method.clone(),
            mech: stages.mechanisation,
            monitor: stages.plausibility,
        })
    }

    /// A new alignment: fresh mechanisation and monitor.
    fn reset(&mut self) -> anyhow::Result<()> {
        *self = Mechanise::new(&self.method)?;
        Ok(())
    }
}

impl Stage for Mechanise {
    type In = Accepted;
    type Out = Mechanised;

    fn step(
        &mut self,
        msg: Input,
        emit: &mut dyn FnMut(Msg<Mechanised>) -> anyhow::Result<()>,
    ) -> anyhow::Result<()> {
        let msg = match msg {
            Msg::Sample(Accepted { id, sample }) => match self.mech.push(&sample) {
                Ok(epoch) => {
                    let start = self.mech.start_time().unwrap_or(sample.t - sample.dt);
                    let finding = match (&epoch, &mut self.monitor) {
                        (Some(e), Some(monitor)) => monitor.observe(e),
                        _ => None,
                    };
                    Msg::Sample(Mechanised {
                        id,
                        elapsed_s: sample.t - start,
                        epoch,
                        finding,
                    })
                }
                Err(e) => {
                    warn!(
                        seq = id.seq,
                        "the mechanisation refused an accepted sample: {e}"
                    );
                    self.reset()?;
                    emit(Msg::Restart(RestartCause::Mechanisation(e)))?;
                    Msg::Sample(Mechanised {
                        id,
                        elapsed_s: 0.0,
                        epoch: None,
                        finding: None,
                    })
                }
            },
            Msg::Restart(cause) => {
                self.reset()?;
                Msg::Restart(cause)
            }
            Msg::Status(counters) => Msg::Status(counters),
        };
        emit(msg)
    }
}

/// Per-axis identification stage, the three axes one after the other on this thread.
struct InlineAxes {
    method: Method,
    axes: Option<[AxisStage; 3]>,
}

impl InlineAxes {
    fn new(method: &Method) -> anyhow::Result<InlineAxes> {
        Ok(InlineAxes {
            method: method.clone(),
            axes: method.build()?.axes,
        })
    }

    /// One sample's epoch (if it completes one) through the three axes.
    fn identify(&mut self, m: Mechanised) -> Identified {
        let snapshots = match (&m.epoch, self.axes.as_mut()) {
            (Some(epoch), Some(a)) => {
                lockstep([a[0].update(epoch), a[1].update(epoch), a[2].update(epoch)])
            }
            _ => None,
        };
        identified(m, snapshots)
    }

    /// A new alignment: fresh axes.
    fn restart(&mut self) -> anyhow::Result<()> {
        self.axes = self.method.build()?.axes;
        Ok(())
    }
}

impl Stage for InlineAxes {
    type In = Mechanised;
    type Out = Identified;

    fn step(
        &mut self,
        msg: Msg<Mechanised>,
        emit: &mut dyn FnMut(Msg<Identified>) -> anyhow::Result<()>,
    ) -> anyhow::Result<()> {
        let msg = match msg {
            Msg::Sample(m) => Msg::Sample(self.identify(m)),
            Msg::Restart(cause) => {
                self.restart()?;
                Msg::Restart(cause)
            }
            Msg::Status(counters) => Msg::Status(counters),
        };
        emit(msg)
    }
}

fn identified(m: Mechanised, axes: Option<[AxisSnapshot; 3]>) -> Identified {
    Identified {
        id: m.id,
        elapsed_s: m.elapsed_s,
        epoch: m.epoch,
        axes,
        finding: m.finding,
    }
}

/// Attitude solve stage: the method's solver, one estimate per sample.
struct Solve {
    method: Method,
    solver: Box<dyn Solver>,
}

impl Solve {
    fn new(method: &Method) -> anyhow::Result<Solve> {
        Ok(Solve {
            method: method.clone(),
            solver: method.build()?.solver,
        })
    }
}

impl Stage for Solve {
    type In = Identified;
    type Out = Solved;

    fn step(
        &mut self,
        msg: Msg<Identified>,
        emit: &mut dyn FnMut(Output) -> anyhow::Result<()>,
    ) -> anyhow::Result<()> {
        let msg = match msg {
            Msg::Sample(s) => {
                if let Some(epoch) = &s.epoch {
                    self.solver.observe(epoch, s.axes.as_ref());
                }
                Msg::Sample(Solved {
                    id: s.id,
                    elapsed_s: s.elapsed_s,
                    estimate: self.solver.solve(),
                    finding: s.finding,
                })
            }
            Msg::Restart(cause) => {
                self.solver = self.method.build()?.solver;
                Msg::Restart(cause)
            }
            Msg::Status(counters) => Msg::Status(counters),
        };
        emit(msg)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use sins_align::sim::{Scenario, Simulator};
    use sins_align::{Aligner, METHODS};

    /// Simulated samples as the daemon sees them: through integer ns and back.
    fn samples(seconds: f64) -> Vec<(SampleId, ImuSample)> {
        let mut scenario = Scenario::by_name("sway").unwrap();
        scenario.duration_s = seconds;
        Simulator::new(&scenario, 1)
            .unwrap()
            .enumerate()
            .map(|(k, s)| {
                let t_ns = (s.t * 1e9).round() as u64;
                let dt_ns = (s.dt * 1e9).round() as u64;
                let sample = ImuSample {
                    t: t_ns as f64 / 1e9,
                    dt: dt_ns as f64 / 1e9,
                    ..s
                };
                let id = SampleId {
                    seq: k as u64,
                    t_ns,
                    send_ns: 0,
                };
                (id, sample)
            })
            .collect()
    }

    fn method(name: &str, subsamples: usize) -> Method {
        let mut config = AlignmentConfig::default();
        config.site.latitude_deg = Some(34.0);
        config.method = sins_align::MethodConfig::by_name(name).unwrap();
        config.mechanisation.subsamples = subsamples;
        Method { config }
    }

    /// Runs the pipeline; `restart_at` puts a restart marker before that sample.
    fn through_pipeline(
        method: &Method,
        parallel_axes: bool,
        input: &[(SampleId, ImuSample)],
        restart_at: Option<usize>,
    ) -> Vec<Output> {
        let settings = Settings {
            method: method.clone(),
            parallel_axes,
            queue_capacity: 16,
        };
        let mut outputs = Vec::new();
        run(
            &settings,
            |tx| {
                for (k, (id, sample)) in input.iter().enumerate() {
                    if restart_at == Some(k) {
                        tx.send(Msg::Restart(RestartCause::Requested))?;
                    }
                    tx.send(Msg::Sample(Accepted {
                        id: *id,
                        sample: *sample,
                    }))?;
                }
                tx.send(Msg::Status(Counters::default()))?;
                Ok(())
            },
            || Ok(Collect(&mut outputs)),
        )
        .unwrap();
        outputs
    }

    /// A sink that keeps every output.
    struct Collect<'a>(&'a mut Vec<Output>);

    impl Sink for Collect<'_> {
        fn put(&mut self, msg: Output) -> anyhow::Result<()> {
            self.0.push(msg);
            Ok(())
        }

        fn load(&mut self, _: &Load) {}

        fn finish(self) -> anyhow::Result<()> {
            Ok(())
        }
    }

    /// What the offline tool computes: `Stages::push` then `estimate` per sample.
    fn offline(
        method: &Method,
        input: &[(SampleId, ImuSample)],
        restart_at: Option<usize>,
    ) -> Vec<Option<Estimate>> {
        let mut stages = method.build().unwrap();
        input
            .iter()
            .enumerate()
            .map(|(k, (_, sample))| {
                if restart_at == Some(k) {
                    stages = method.build().unwrap();
                }
                stages.push(sample).unwrap();
                stages.estimate()
            })
            .collect()
    }

    fn answers(outputs: &[Output]) -> Vec<&Solved> {
        outputs
            .iter()
            .filter_map(|m| match m {
                Msg::Sample(s) => Some(s),
                _ => None,
            })
            .collect()
    }

    fn assert_identical(
        method: &Method,
        input: &[(SampleId, ImuSample)],
        restart_at: Option<usize>,
    ) {
        let expected = offline(method, input, restart_at);
        assert!(
            expected.iter().filter(|e| e.is_some()).count() > input.len() / 2,
            "{}: too few estimates to compare",
            method.config.method.name()
        );
        for parallel in [false, true] {
            let outputs = through_pipeline(method, parallel, input, restart_at);
            let got = answers(&outputs);
            assert_eq!(got.len(), input.len(), "one answer per sample");
            for (k, (answer, want)) in got.iter().zip(&expected).enumerate() {
                assert_eq!(answer.id, input[k].0, "answers in input order");
                // `==` on every f64 of the estimate: bit-identical, not merely close.
                assert_eq!(
                    &answer.estimate,
                    want,
                    "{} parallel={parallel}: sample {k} differs",
                    method.config.method.name()
                );
            }
            assert!(
                matches!(outputs.last(), Some(Msg::Status(_))),
                "markers stay in order"
            );
        }
    }

    #[test]
    fn every_method_is_bit_identical_to_stages_push_inline_and_parallel() {
        let input = samples(12.0);
        for name in METHODS {
            assert_identical(&method(name, 1), &input, None);
        }
    }

    #[test]
    fn the_default_method_with_sub_samples_and_a_restart_is_bit_identical() {
        let input = samples(25.0);
        assert_identical(&method(sins_align::DEFAULT_METHOD, 1), &input, Some(1500));
        assert_identical(&method(sins_align::DEFAULT_METHOD, 4), &input, Some(2001));
    }

    #[test]
    fn the_restart_marker_resets_every_stage_at_the_same_sample() {
        let input = samples(12.0);
        let m = method(sins_align::DEFAULT_METHOD, 1);
        for parallel in [false, true] {
            let outputs = through_pipeline(&m, parallel, &input, Some(1500));
            let restart = outputs
                .iter()
                .position(|o| matches!(o, Msg::Restart(RestartCause::Requested)))
                .unwrap();
            assert_eq!(restart, 1500, "the marker keeps its place in the stream");
            let after = answers(&outputs[restart..]);
            // A fresh alignment: elapsed time starts again and there is no estimate for 5 s.
            assert!((after[0].elapsed_s - 0.005).abs() < 1e-12);
            assert!(after[..900].iter().all(|s| s.estimate.is_none()));
        }
    }

    /// A sink that fails on its second output.
    struct FailSecond(usize);

    impl Sink for FailSecond {
        fn put(&mut self, _: Output) -> anyhow::Result<()> {
            self.0 += 1;
            if self.0 == 2 {
                anyhow::bail!("disk full");
            }
            Ok(())
        }

        fn load(&mut self, _: &Load) {}

        fn finish(self) -> anyhow::Result<()> {
            panic!("a failed sink is not finished")
        }
    }

    #[test]
    fn a_failing_sink_stops_the_pipeline_with_its_error() {
        let input = samples(2.0);
        for parallel_axes in [false, true] {
            let settings = Settings {
                method: method("pkf", 1),
                parallel_axes,
                queue_capacity: 4,
            };
            let err = run(
                &settings,
                |tx| {
                    for (id, sample) in &input {
                        tx.send(Msg::Sample(Accepted {
                            id: *id,
                            sample: *sample,
                        }))?;
                    }
                    Ok(())
                },
                || Ok(FailSecond(0)),
            )
            .unwrap_err();
            assert_eq!(
                format!("{err:#}"),
                "publish stage: disk full",
                "parallel_axes={parallel_axes}"
            );
        }
    }

    /// A sink that keeps the load given with the last status.
    struct LastLoad<'a>(&'a mut Option<Load>);

    impl Sink for LastLoad<'_> {
        fn put(&mut self, _: Output) -> anyhow::Result<()> {
            Ok(())
        }

        fn load(&mut self, load: &Load) {
            *self.0 = Some(*load);
        }

        fn finish(self) -> anyhow::Result<()> {
            Ok(())
        }
    }

    #[test]
    fn the_load_shows_a_backlog_taken_in_bounded_batches() {
        let input = samples(3.0);
        for (parallel_axes, flush_every) in [(false, 1), (true, 1), (true, 100)] {
            let settings = Settings {
                method: method("pkf", 1),
                parallel_axes,
                queue_capacity: 64,
            };
            let mut load = None;
            run(
                &settings,
                |tx| {
                    for (k, (id, sample)) in input.iter().enumerate() {
                        tx.send(Msg::Sample(Accepted {
                            id: *id,
                            sample: *sample,
                        }))?;
                        if (k + 1) % flush_every == 0 {
                            tx.flush()?;
                        }
                    }
                    tx.send(Msg::Status(Counters::default()))?;
                    Ok(())
                },
                || Ok(LastLoad(&mut load)),
            )
            .unwrap();
            let load = load.expect("a status was published");
            let peaks = load.stages.map(|s| s.batch_peak);
            let ingest = peaks[0];
            // A paced stream (a flush per sample) is taken one sample at a time; a backlog of
            // 100 per wake-up shows as such: 100 gone straight on (batches are tried only
            // MIN_TRIAL_GAP into the run) or batches bounded by the capacity.
            let want = if flush_every == 1 { 1 } else { 100 };
            assert_eq!(
                ingest, want,
                "parallel_axes={parallel_axes} every {flush_every}"
            );
            assert!(peaks[2] <= peaks[0] && peaks[2] > 0, "{peaks:?}");
            assert!(load.stages.iter().all(|s| s.queue_peak >= s.batch_peak));
        }
    }

    /// What a sink saw, in order: an answer (by IMU seq) or the end of a batch.
    #[derive(Debug, Clone, Copy, PartialEq)]
    enum Seen {
        Answer(u64),
        Flush,
    }

    /// A sink that logs its answers and flushes.
    struct Flushes<'a>(&'a mut Vec<Seen>);

    impl Sink for Flushes<'_> {
        fn put(&mut self, msg: Output) -> anyhow::Result<()> {
            if let Msg::Sample(s) = msg {
                self.0.push(Seen::Answer(s.id.seq));
            }
            Ok(())
        }

        fn load(&mut self, _: &Load) {}

        fn flush(&mut self) -> anyhow::Result<()> {
            self.0.push(Seen::Flush);
            Ok(())
        }

        fn finish(self) -> anyhow::Result<()> {
            Ok(())
        }
    }

    /// Checks that `seen` has every answer to `input` once and a flush right after the answer
    /// ending each batch: every `batch`-th message of a wake-up of `per_wake_up`, and its last.
    fn assert_flushed_per_batch(
        seen: &[Seen],
        input: &[(SampleId, ImuSample)],
        per_wake_up: usize,
        batch: usize,
        label: &str,
    ) {
        for wake_up in input.chunks(per_wake_up) {
            for (k, (id, _)) in wake_up.iter().enumerate() {
                let at = seen
                    .iter()
                    .position(|s| *s == Seen::Answer(id.seq))
                    .unwrap_or_else(|| panic!("{label}: no answer to {}", id.seq));
                let ends_batch = (k + 1) % batch == 0 || k + 1 == wake_up.len();
                if ends_batch {
                    assert_eq!(
                        seen.get(at + 1),
                        Some(&Seen::Flush),
                        "{label}: after {}",
                        id.seq
                    );
                }
            }
        }
        let answers = seen.iter().filter(|s| matches!(s, Seen::Answer(_))).count();
        assert_eq!(answers, input.len(), "{label}");
    }

    /// Every wake-up's messages end with a flush of the sink after their last answer, in both
    /// modes (here straight on: batches are tried only [`MIN_TRIAL_GAP`] into a run): what the
    /// publish stage holds back for a batch (its notification) never waits for the next one.
    #[test]
    fn every_batch_ends_with_a_flush_after_its_answers() {
        let input = samples(2.0);
        for (parallel_axes, per_wake_up) in [(false, 1), (false, 37), (true, 1), (true, 37)] {
            let settings = Settings {
                method: method("pkf", 1),
                parallel_axes,
                queue_capacity: 16,
            };
            let mut seen = Vec::new();
            run(
                &settings,
                |tx| {
                    for wake_up in input.chunks(per_wake_up) {
                        for (id, sample) in wake_up {
                            tx.send(Msg::Sample(Accepted {
                                id: *id,
                                sample: *sample,
                            }))?;
                        }
                        tx.flush()?;
                    }
                    Ok(())
                },
                || Ok(Flushes(&mut seen)),
            )
            .unwrap();
            let label = format!("parallel_axes={parallel_axes}, {per_wake_up} per wake-up");
            assert_flushed_per_batch(&seen, &input, per_wake_up, per_wake_up, &label);
        }
    }

    #[test]
    fn axes_on_the_workers_are_bit_identical_to_inline_axes() {
        let m = method("pkf", 1);
        let input = samples(12.0);
        let mut mechanise = Mechanise::new(&m).unwrap();
        let mut mechanised = Vec::new();
        for (k, (id, sample)) in input.iter().enumerate() {
            if k == 1500 {
                mechanised.push(Msg::Restart(RestartCause::Requested));
            }
            let msg = Msg::Sample(Accepted {
                id: *id,
                sample: *sample,
            });
            mechanise
                .step(msg, &mut |o| {
                    mechanised.push(o);
                    Ok(())
                })
                .unwrap();
        }
        let snapshots = |msgs: &[Msg<Identified>]| -> Vec<Option<[AxisSnapshot; 3]>> {
            msgs.iter()
                .filter_map(|msg| match msg {
                    Msg::Sample(i) => Some(i.axes),
                    _ => None,
                })
                .collect()
        };
        let mut inline = InlineAxes::new(&m).unwrap();
        let mut expected = Vec::new();
        for msg in mechanised.clone() {
            inline
                .step(msg, &mut |o| {
                    expected.push(o);
                    Ok(())
                })
                .unwrap();
        }
        let workers = AxisWorkers::spawn().unwrap();
        let mut axes = InlineAxes::new(&m).unwrap();
        let mut got = Vec::new();
        for batch in mechanised.chunks(100) {
            got.extend(workers.identify(&mut axes, batch.to_vec()).unwrap());
        }
        let (want, got) = (snapshots(&expected), snapshots(&got));
        assert_eq!(want.len(), input.len());
        assert!(want.iter().filter(|s| s.is_some()).count() > 10);
        assert_eq!(want, got);
    }

    #[test]
    fn batches_spread_over_the_workers_are_bit_identical_to_the_offline_tool() {
        let m = method(sins_align::DEFAULT_METHOD, 1);
        let input = samples(25.0);
        let restart_at = 1500;
        let expected = offline(&m, &input, Some(restart_at));
        let mut outputs = Vec::new();
        let mut b = Batched::new(&m, 64, Collect(&mut outputs)).unwrap();
        // Batches always pay here: every wake-up's messages are collected and spread.
        b.costs.straight_ns = f64::INFINITY;
        b.collecting = b.workers.start();
        assert!(b.collecting, "the workers were not started");
        for (k, (id, sample)) in input.iter().enumerate() {
            if k == restart_at {
                b.send(Msg::Restart(RestartCause::Requested)).unwrap();
            }
            let msg = Msg::Sample(Accepted {
                id: *id,
                sample: *sample,
            });
            b.send(msg).unwrap();
            // Wake-ups of 50 (and the capacity's 64 within none of them).
            if k % 50 == 49 {
                b.flush().unwrap();
                assert!(b.collecting, "sample {k}: batches stopped");
            }
        }
        b.flush().unwrap();
        assert!(b.costs.batched_ns.is_finite(), "no batch was spread");
        drop(b);
        let got = answers(&outputs);
        assert_eq!(got.len(), input.len(), "one answer per sample");
        for (k, (answer, want)) in got.iter().zip(&expected).enumerate() {
            assert_eq!(answer.id, input[k].0, "answers in input order");
            assert_eq!(&answer.estimate, want, "sample {k} differs");
        }
    }

    /// Batches collected and spread over the workers flush the sink after each full batch (the
    /// capacity's 16) and at the end of each wake-up (37 messages: 16 + 16 + 5).
    #[test]
    fn batches_on_the_workers_flush_after_each_batch() {
        let m = method(sins_align::DEFAULT_METHOD, 1);
        let input = samples(3.0);
        let mut seen = Vec::new();
        let mut b = Batched::new(&m, 16, Flushes(&mut seen)).unwrap();
        b.costs.straight_ns = f64::INFINITY;
        b.collecting = b.workers.start();
        for wake_up in input.chunks(37) {
            for (id, sample) in wake_up {
                b.send(Msg::Sample(Accepted {
                    id: *id,
                    sample: *sample,
                }))
                .unwrap();
            }
            b.flush().unwrap();
            assert!(b.collecting, "batches stopped");
        }
        assert!(b.costs.batched_ns.is_finite(), "no batch was spread");
        drop(b);
        assert_flushed_per_batch(&seen, &input, 37, 16, "on the workers");
    }

    /// A wake-up that finds more than a batch's capacity waiting is taken in full batches, and the
    /// ingest stage's load shows the whole backlog it found, not the last batch.
    #[test]
    fn a_backlog_larger_than_a_batch_shows_whole_at_ingest() {
        let m = method(sins_align::DEFAULT_METHOD, 1);
        let input = samples(3.0);
        let mut outputs = Vec::new();
        let mut b = Batched::new(&m, 64, Collect(&mut outputs)).unwrap();
        b.costs.straight_ns = f64::INFINITY;
        b.collecting = b.workers.start();
        for (id, sample) in &input[..500] {
            b.send(Msg::Sample(Accepted {
                id: *id,
                sample: *sample,
            }))
            .unwrap();
        }
        b.flush().unwrap();
        let [ingest, mechanisation, ..] = b.load.stages;
        assert_eq!((ingest.queue, ingest.batch), (500, 500));
        // 7 full batches of 64, then the wake-up's last 52.
        assert_eq!(mechanisation.batch_peak, 64);
        assert_eq!(mechanisation.batch, 500 - 7 * 64);
    }

    #[test]
    fn a_stream_without_a_backlog_goes_straight_on_without_workers() {
        let m = method("pkf", 1);
        let input = samples(3.0);
        let mut outputs = Vec::new();
        let mut b = Batched::new(&m, 64, Collect(&mut outputs)).unwrap();
        // Every trial due at once, from the first message on.
        b.costs.next_trial = Instant::now();
        for (k, (id, sample)) in input.iter().enumerate() {
            let msg = Msg::Sample(Accepted {
                id: *id,
                sample: *sample,
            });
            b.send(msg).unwrap();
            // A paced stream: one message per wake-up, then wake-ups of half a trial batch.
            if k < 300 || k % 32 == 31 {
                b.flush().unwrap();
            }
            assert!(!b.collecting, "sample {k}: a batch was collected");
        }
        assert_eq!(b.costs.straight_ns, 0.0, "messages were timed");
        assert!(
            matches!(b.workers, Workers::NotStarted),
            "the workers were started"
        );
        // Wake-ups of a whole trial batch: the second one is timed, the third collected and
        // spread.
        for wake_up in 0..2 {
            for (id, sample) in &input[..64] {
                let msg = Msg::Sample(Accepted {
                    id: *id,
                    sample: *sample,
                });
                b.send(msg).unwrap();
            }
            b.flush().unwrap();
            assert_eq!(b.collecting, wake_up == 1, "wake-up {wake_up}");
        }
        assert!(b.costs.straight_ns > 0.0, "the backlog was not timed");
        assert!(
            matches!(b.workers, Workers::Running(_)),
            "the workers were not started for the trial"
        );
    }

    #[test]
    fn a_trial_that_could_not_be_spread_waits_for_the_gap() {
        let t0 = Instant::now();
        // A queue capacity of one still makes trials of two (a batch of one spreads nothing).
        let mut costs = FanOutCosts::new(t0, 1);
        assert_eq!(costs.trial_batch, 2);
        costs.straight(Duration::from_micros(1));
        let later = t0 + MIN_TRIAL_GAP;
        assert!(!costs.collect(1, || later), "one message is no backlog");
        assert!(costs.collect(2, || later));
        costs.postpone(later);
        let gap_end = later + MIN_TRIAL_GAP;
        assert!(!costs.collect(2, || gap_end - Duration::from_micros(1)));
        assert!(costs.collect(2, || gap_end));
    }

    #[test]
    fn batches_are_collected_only_while_they_pay() {
        let us = Duration::from_micros;
        let t0 = Instant::now();
        let mut costs = FanOutCosts::new(t0, TRIAL_BATCH);
        let later = t0 + MIN_TRIAL_GAP;
        let backlog = TRIAL_BATCH;
        assert!(!costs.time_this(), "nothing is timed before a backlog");
        assert!(!costs.collect(backlog - 1, || later));
        assert!(!costs.time_this(), "nor after less than a trial batch");
        assert!(
            !costs.collect(backlog, || later),
            "the straight-on cost is measured first"
        );
        assert!(
            costs.time_this() && !costs.time_this(),
            "one message in 16 is timed after a backlog"
        );
        costs.straight(us(2));
        assert!(!costs.collect(backlog, || later - us(1)));
        assert!(
            !costs.collect(backlog - 1, || later),
            "a trial needs a backlog of a trial batch"
        );
        assert!(costs.collect(backlog, || later), "then a batch is tried");
        // A preempted reading moves the mean by at most COST_WEIGHT of it.
        costs.straight(Duration::from_millis(5));
        assert!(
            (costs.straight_ns - 2250.0).abs() < 1e-9,
            "{}",
            costs.straight_ns
        );
        // A batch at 1 µs per message pays: batches go on while more than one message waits,
        // whatever the time.
        costs.fanned(1000, us(1000), later);
        assert!(costs.collect(2, || later));
        assert!(
            !costs.collect(1, || later),
            "a paced stream goes straight on"
        );
        // One at 3 µs per message loses: straight on for MIN_TRIAL_GAP.
        costs.fanned(1000, us(3000), later);
        assert!(!costs.collect(backlog, || later + MIN_TRIAL_GAP - us(1)));
        assert!(
            costs.collect(backlog, || later + MIN_TRIAL_GAP),
            "tried again after the gap"
        );
        // Each loss doubles the gap, up to MAX_TRIAL_GAP.
        let (mut now, mut gap) = (later + MIN_TRIAL_GAP, MIN_TRIAL_GAP);
        for _ in 0..10 {
            gap = (gap * 2).min(MAX_TRIAL_GAP);
            costs.fanned(1000, us(3000), now);
            assert!(!costs.collect(backlog, || now + gap - us(1)), "gap {gap:?}");
            now += gap;
            assert!(costs.collect(backlog, || now), "gap {gap:?}");
        }
        assert_eq!(gap, MAX_TRIAL_GAP);
        // A win resets the gap.
        costs.fanned(1000, us(1000), now);
        costs.fanned(1000, us(3000), now);
        assert!(costs.collect(backlog, || now + MIN_TRIAL_GAP));
    }
}

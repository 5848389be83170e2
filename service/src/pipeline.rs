//! The daemon's pipeline, in one place.
//!
//! ```text
//!            ┌────────┐  q  ┌───────────────┐  q  ┌──────┐  q  ┌───────┐  q  ┌─────────┐
//!  P/imu ──▶ │ ingest │ ──▶ │ mechanisation │ ──▶ │ axes │ ──▶ │ solve │ ──▶ │ publish │ ──▶ P/attitude
//!            └────────┘     └───────────────┘     └──────┘     └───────┘     └─────────┘ ──▶ P/status
//!  P/control ──┘ validate,    b0 epochs         inline, or          C_b^n,     state, NaN
//!               count, gaps   (Mechanisation)   --parallel-axes:    σ          before the first
//!                                                ├▶ axis 0 ┐                  estimate, latency,
//!                                                ├▶ axis 1 ┤ workers,         recording
//!                                                └▶ axis 2 ┘ one AxisStage each
//! ```
//!
//! `q` is a bounded crossbeam channel of `queue_capacity` messages (`--parallel-axes` only). A
//! full queue blocks the stage before it (backpressure), so nothing is dropped inside the
//! daemon; when the ingest stage itself falls behind, iceoryx2's safe overflow drops the oldest
//! IMU samples, which the ingest stage counts from the sequence gaps.
//!
//! The three method stages ([`Mechanise`], [`InlineAxes`] or the axis workers, [`Solve`]) each
//! implement one [`Stage::step`]; the ingest stage hands its messages to an [`Inlet`] and the
//! publish stage is a [`Sink`]. Where they run:
//! - **by default, run to completion on one thread**: the thread that owns the `P/imu`
//!   subscriber validates each sample, then its [`Inline`] inlet steps the three method stages
//!   and the publish step (the `P/attitude` and `P/status` ports live on that thread too). No
//!   thread hand-off between `P/imu` and `P/attitude`: on a 2-vCPU machine each wake-up of a
//!   sleeping thread costs tens of µs, the arithmetic a few µs (BENCHMARKS.md), and a
//!   busy-polling ingest (`--busy-poll`) answers without any futex wake-up;
//! - **with `--parallel-axes`**: every box is a thread joined by the queues, and the axes stage
//!   fans each epoch out to three worker threads.
//!
//! Three kinds of message flow through every stage, in order ([`Msg`]): one per accepted IMU
//! sample (so every accepted sample gets exactly one attitude answer), restart markers (each
//! stage resets its part of the method when the marker passes, so all stages restart at the
//! same sample) and counter snapshots (the publish stage turns each into one `P/status`).
//!
//! The three method stages run exactly the code of [`Stages::push`](sins_align::Aligner::push)
//! followed by [`estimate`](sins_align::Aligner::estimate) (mechanisation, then each axis, then
//! the solver), so the daemon's numbers are bit-identical to the offline tool's on the same
//! samples, with or without parallel axes (see the tests below).
//!
//! The stages end in order when the ingest stage ends (SIGINT/SIGTERM): each one drains its
//! queue, then closes the next (run to completion: everything the ingest stage sent is already
//! published when it returns), and the sink publishes a final status.

use std::thread;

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

/// Sends or fails with [`Disconnected`] (blocks while the queue is full: backpressure).
pub fn send<T>(out: &Sender<T>, msg: T) -> Result<(), Disconnected> {
    out.send(msg).map_err(|_| Disconnected)
}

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
    /// Per-axis identification on three worker threads.
    pub parallel_axes: bool,
    /// Capacity of each queue, messages (at least 1).
    pub queue_capacity: usize,
}

/// Where the ingest stage puts what it accepts, in order.
///
/// With `--parallel-axes` the bounded queue to the mechanisation thread; by default an
/// [`Inline`] runner that steps the method stages and the publish step to completion on the
/// caller's thread (the thread that owns the IMU subscriber).
pub trait Inlet {
    /// Passes one message on (a queue blocks while full: backpressure); [`Disconnected`] once
    /// the pipeline behind it has ended.
    fn send(&mut self, msg: Input) -> Result<(), Disconnected>;
}

impl Inlet for Sender<Input> {
    fn send(&mut self, msg: Input) -> Result<(), Disconnected> {
        send(self, msg)
    }
}

impl<I: Inlet + ?Sized> Inlet for &mut I {
    fn send(&mut self, msg: Input) -> Result<(), Disconnected> {
        (**self).send(msg)
    }
}

/// The last stage (publish), as the pipeline drives it.
pub trait Sink {
    /// Handles one output; an error ends the pipeline.
    fn put(&mut self, msg: Output) -> anyhow::Result<()>;
    /// After the last output (not after a failed [`put`](Sink::put)).
    fn finish(self) -> anyhow::Result<()>;
}

/// Runs the pipeline until `source` returns and everything it sent has left the sink.
///
/// `open_sink` is called on the thread that then feeds the sink, since the IPC ports are
/// `!Send`. Without `parallel_axes` one thread (`alignd-ingest`) opens the sink, then runs
/// `source` with an [`Inline`] inlet: validation, the method stages and publishing run to
/// completion there, sample by sample. With it `source` and the sink each have their own
/// thread, as does every method stage, joined by bounded queues. Returns the first stage failure
/// that is not just a consequence of another stage ending; the others are logged.
pub fn run<Src, Open, K>(settings: &Settings, source: Src, open_sink: Open) -> anyhow::Result<()>
where
    Src: FnOnce(&mut dyn Inlet) -> anyhow::Result<()> + Send,
    Open: FnOnce() -> anyhow::Result<K> + Send,
    K: Sink,
{
    let capacity = settings.queue_capacity.max(1);
    let method = &settings.method;
    let results = if settings.parallel_axes {
        let (input_tx, input_rx) = bounded::<Input>(capacity);
        let (mech_tx, mech_rx) = bounded::<Msg<Mechanised>>(capacity);
        let (axes_tx, axes_rx) = bounded::<Msg<Identified>>(capacity);
        let (solved_tx, solved_rx) = bounded::<Output>(capacity);
        thread::scope(|scope| {
            join_stages(vec![
                spawn_stage(scope, "ingest", move || {
                    let mut input_tx = input_tx;
                    source(&mut input_tx)
                }),
                spawn_stage(scope, "mechanisation", move || {
                    pump(Mechanise::new(method)?, input_rx, mech_tx)
                }),
                spawn_stage(scope, "axes", move || {
                    identify(method, capacity, mech_rx, axes_tx)
                }),
                spawn_stage(scope, "solve", move || {
                    pump(Solve::new(method)?, axes_rx, solved_tx)
                }),
                spawn_stage(scope, "publish", move || {
                    let mut sink = open_sink()?;
                    for msg in solved_rx {
                        sink.put(msg)?;
                    }
                    sink.finish()
                }),
            ])
        })
    } else {
        thread::scope(|scope| {
            let spawned = thread::Builder::new()
                .name("alignd-ingest".to_owned())
                .spawn_scoped(scope, move || run_inline(method, source, open_sink));
            match spawned {
                Ok(handle) => handle.join().unwrap_or_else(|_| {
                    vec![("ingest", Err(anyhow::anyhow!("the ingest thread panicked")))]
                }),
                Err(e) => vec![(
                    "spawn",
                    Err(anyhow::anyhow!("cannot start a pipeline thread: {e}")),
                )],
            }
        })
    };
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

/// The default pipeline on the calling thread: opens the sink, then feeds `source`'s messages
/// through [`Inline`]. Each part's result by stage name, the failure that ended it first.
fn run_inline<Src, Open, K>(
    method: &Method,
    source: Src,
    open_sink: Open,
) -> Vec<(&'static str, anyhow::Result<()>)>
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
    /// The stage (`alignment` or `publish`) that failed and its error; every later
    /// [`send`](Inlet::send) is [`Disconnected`].
    failure: Option<(&'static str, anyhow::Error)>,
}

/// Mechanisation, inline axes and solve, composed.
struct InlineStages {
    mechanise: Mechanise,
    axes: InlineAxes,
    solve: Solve,
}

impl<K: Sink> Inline<K> {
    fn new(method: &Method, sink: K) -> anyhow::Result<Inline<K>> {
        let stages = InlineStages {
            mechanise: Mechanise::new(method)?,
            axes: InlineAxes::new(method)?,
            solve: Solve::new(method)?,
        };
        Ok(Inline {
            stages: Box::new(stages),
            sink,
            failure: None,
        })
    }
}

impl<K: Sink> Inlet for Inline<K> {
    fn send(&mut self, msg: Input) -> Result<(), Disconnected> {
        if self.failure.is_some() {
            return Err(Disconnected);
        }
        let InlineStages {
            mechanise,
            axes,
            solve,
        } = &mut *self.stages;
        let sink = &mut self.sink;
        let mut sink_failed = false;
        let stepped = mechanise.step(msg, &mut |m| {
            axes.step(m, &mut |i| {
                solve.step(i, &mut |o| sink.put(o).inspect_err(|_| sink_failed = true))
            })
        });
        match stepped {
            Ok(()) => Ok(()),
            Err(e) => {
                let stage = if sink_failed { "publish" } else { "alignment" };
                self.failure = Some((stage, e));
                Err(Disconnected)
            }
        }
    }
}

type StageHandle<'scope> = thread::ScopedJoinHandle<'scope, anyhow::Result<()>>;
type Spawned<'scope> = std::io::Result<(&'static str, StageHandle<'scope>)>;

/// Starts one stage on a named thread (`alignd-<name>`, shown in the logs).
fn spawn_stage<'scope>(
    scope: &'scope thread::Scope<'scope, '_>,
    name: &'static str,
    stage: impl FnOnce() -> anyhow::Result<()> + Send + 'scope,
) -> Spawned<'scope> {
    thread::Builder::new()
        .name(format!("alignd-{name}"))
        .spawn_scoped(scope, stage)
        .map(|handle| (name, handle))
}

/// Waits for every stage thread; each stage's result by name.
fn join_stages(spawned: Vec<Spawned<'_>>) -> Vec<(&'static str, anyhow::Result<()>)> {
    spawned
        .into_iter()
        .map(|spawned| match spawned {
            Ok((name, handle)) => (
                name,
                handle
                    .join()
                    .unwrap_or_else(|_| Err(anyhow::anyhow!("the {name} thread panicked"))),
            ),
            Err(e) => (
                "spawn",
                Err(anyhow::anyhow!("cannot start a pipeline thread: {e}")),
            ),
        })
        .collect()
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

/// A stage on its own thread: from its input queue to its output queue until the input closes.
fn pump<S: Stage>(
    mut stage: S,
    input: Receiver<Msg<S::In>>,
    out: Sender<Msg<S::Out>>,
) -> anyhow::Result<()> {
    for msg in input {
        stage.step(msg, &mut |m| Ok(send(&out, m)?))?;
    }
    Ok(())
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

/// Per-axis identification stage with `--parallel-axes`: fanned out to three workers that each
/// own one [`AxisStage`]. Methods without axes pass through inline.
fn identify(
    method: &Method,
    capacity: usize,
    input: Receiver<Msg<Mechanised>>,
    out: Sender<Msg<Identified>>,
) -> anyhow::Result<()> {
    match method.build()?.axes {
        Some(axes) => identify_parallel(axes, capacity, input, out),
        None => pump(InlineAxes::new(method)?, input, out),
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
            Msg::Sample(m) => {
                let snapshots = match (&m.epoch, self.axes.as_mut()) {
                    (Some(epoch), Some(a)) => {
                        lockstep([a[0].update(epoch), a[1].update(epoch), a[2].update(epoch)])
                    }
                    _ => None,
                };
                Msg::Sample(identified(m, snapshots))
            }
            Msg::Restart(cause) => {
                self.axes = self.method.build()?.axes;
                Msg::Restart(cause)
            }
            Msg::Status(counters) => Msg::Status(counters),
        };
        emit(msg)
    }
}

/// A job for one axis worker.
enum AxisJob {
    /// Update with this epoch and send the snapshot back.
    Update(Epoch),
    /// Start over with a fresh stage.
    Reset,
}

fn identify_parallel(
    axes: [AxisStage; 3],
    capacity: usize,
    input: Receiver<Msg<Mechanised>>,
    out: Sender<Msg<Identified>>,
) -> anyhow::Result<()> {
    thread::scope(|scope| {
        let mut jobs = Vec::with_capacity(3);
        let mut results = Vec::with_capacity(3);
        let mut workers = Vec::with_capacity(3);
        for (i, stage) in axes.into_iter().enumerate() {
            let (job_tx, job_rx) = bounded::<AxisJob>(capacity);
            let (snap_tx, snap_rx) = bounded::<Option<AxisSnapshot>>(capacity);
            let worker = thread::Builder::new()
                .name(format!("alignd-axis{i}"))
                .spawn_scoped(scope, move || axis_worker(stage, job_rx, snap_tx))?;
            jobs.push(job_tx);
            results.push(snap_rx);
            workers.push(worker);
        }
        let fan_out = (|| -> anyhow::Result<()> {
            for msg in input {
                let msg = match msg {
                    Msg::Sample(m) => {
                        let snapshots = match m.epoch {
                            Some(epoch) => {
                                for job in &jobs {
                                    send(job, AxisJob::Update(epoch))?;
                                }
                                let mut snaps = [None; 3];
                                for (slot, result) in snaps.iter_mut().zip(&results) {
                                    *slot = result.recv().map_err(|_| Disconnected)?;
                                }
                                lockstep(snaps)
                            }
                            None => None,
                        };
                        Msg::Sample(identified(m, snapshots))
                    }
                    Msg::Restart(cause) => {
                        for job in &jobs {
                            send(job, AxisJob::Reset)?;
                        }
                        Msg::Restart(cause)
                    }
                    Msg::Status(counters) => Msg::Status(counters),
                };
                send(&out, msg)?;
            }
            Ok(())
        })();
        drop(jobs);
        for worker in workers {
            if worker.join().is_err() {
                anyhow::bail!("an axis worker panicked");
            }
        }
        fan_out
    })
}

/// Owns one axis's identification for the whole run.
fn axis_worker(pristine: AxisStage, jobs: Receiver<AxisJob>, out: Sender<Option<AxisSnapshot>>) {
    let mut stage = pristine.clone();
    for job in jobs {
        match job {
            AxisJob::Update(epoch) => {
                if out.send(stage.update(&epoch)).is_err() {
                    return;
                }
            }
            AxisJob::Reset => stage = pristine.clone(),
        }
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
}

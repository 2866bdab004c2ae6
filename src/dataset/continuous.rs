//! Continuous recordings: one log for every step, or the two triads in
//! separate files joined on the accelerometer's time stamps, cut into steps
//! by explicit ranges (`segmentation = "explicit"`), by the static-interval
//! detector (`auto`, also the free positions of
//! [`crate::dataset::procedure::FreePositions`]) or by a text label column
//! (`column`).
//!
//! Every layout streams: the files are read block by block
//! ([`crate::io::text::for_each_block`]) and each decoded sample goes once
//! through the step accumulators, so memory does not grow with the length
//! of the recording.
//!
//! # Joining two files (`[accel] file`, `[gyro] file`)
//! The joined stream has one sample per accelerometer row. The gyro file is
//! read in a second thread, in lockstep (a bounded queue of two blocks), and
//! its rate is linearly interpolated to each accelerometer time stamp
//! between the two gyro stamps that bracket it (a gyro stamp equal to the
//! accelerometer's is taken as is). The gyro file obeys the time-stamp rules
//! of every sample file on its own (increasing; a step above 1.5 of its
//! nominal interval, its first step, is a gap and an error at its line), so
//! no interpolation spans more than 1.5 gyro intervals. Accelerometer
//! samples before the first gyro stamp or after the last are dropped and
//! counted in a dataset warning; there is no other skew limit. Gyro
//! increments cannot be joined (their interval would change): the gyro of
//! a separate file must be `output = "rate"`.

// Channel-indexed numerics read best with explicit indices.
#![allow(clippy::needless_range_loop)]

use super::accumulate::{StepAccumulator, StepStats, CHANNELS};
use super::decode::{Context, FilePlan, RowDecoder, Triads};
use super::detect::{self, BlockBuilder, DetectParams, Detection};
use super::manifest::{self, OutputKind, Segmentation};
use super::procedure::{free_position_label, Procedure, Step};
use super::{
    check_sample_path, manifest_loc, missing_step, read_samples, step_loc, Collected, Progress,
};
use crate::error::{Error, Location, Result};
use crate::io::fingerprint::Fingerprint;
use crate::io::number_format::fixed;
use std::collections::HashMap;
use std::path::Path;
use std::sync::mpsc::{sync_channel, Receiver};

/// One decoded sample of a continuous recording.
struct Sample<'a> {
    /// 0-based data row (of the accelerometer's file when the triads are in
    /// separate files).
    row: u64,
    /// 1-based line of that row.
    line: u64,
    /// Time stamp, s (with a time column).
    t: Option<f64>,
    /// SI per-sample values (gyro x y z, accelerometer x y z).
    x: [f64; CHANNELS],
    /// The row's text label (column segmentation).
    label: Option<&'a str>,
}

/// The plans of a continuous recording's files (made once per load, so
/// the variants' size difference does not matter).
#[allow(clippy::large_enum_variant)]
enum Plans {
    /// One file with both triads.
    One(FilePlan),
    /// The accelerometer's file and the gyro's.
    Split { accel: FilePlan, gyro: FilePlan },
}

impl Plans {
    /// The file whose rows are the samples (the accelerometer's).
    fn main(&self) -> &FilePlan {
        match self {
            Plans::One(p) | Plans::Split { accel: p, .. } => p,
        }
    }
}

/// What streaming found besides the samples.
struct StreamInfo {
    /// Nominal sample interval of the (accelerometer's) file, s.
    dt_nominal: Option<f64>,
    /// Data rows read from the (accelerometer's) file.
    rows: u64,
    /// Samples delivered (rows minus dropped).
    delivered: u64,
    /// Accelerometer samples before the first gyro stamp (joined files).
    dropped_before: u64,
    /// Accelerometer samples after the last gyro stamp (joined files).
    dropped_after: u64,
    /// The last time stamp delivered.
    last_time: Option<f64>,
    /// Joined files: what the join covered ([`JoinCoverage`]).
    join: Option<JoinCoverage>,
}

/// The smallest share of either file of a split triad (accelerometer rows
/// joined, gyro rows within the accelerometer's time span) a join may use:
/// below it the two files are almost surely on different time scales (ms
/// against s) or clocks, and the join is refused. 0.5: a recording whose
/// triads were started or stopped apart by more than half of it is not one
/// session.
pub const MIN_JOIN_SHARE: f64 = 0.5;

/// How two triad files were joined: their time spans (s, in each file's
/// own stamps) and the rows of each that the join used.
#[derive(Debug, Clone, Copy, Default)]
struct JoinCoverage {
    accel_span: (f64, f64),
    gyro_span: (f64, f64),
    gyro_rows: u64,
    /// Gyro rows whose stamps lie within the accelerometer's span.
    gyro_used: u64,
}

/// The files of the manifest's continuous recording, with their plans.
fn plans(ctx: &Context, dir: &Path, with_label: bool) -> Result<Plans> {
    let m = &ctx.manifest;
    let own = |spec: &manifest::ChannelSpec| spec.file.clone();
    match (own(&m.accel), own(&m.gyro), &m.samples.file) {
        (None, None, None) => Err(Error::input(
            Location::file(&ctx.mt.path).with_field("samples.file"),
            "a continuous layout needs samples.file = \"log.csv\" (or [accel] file and [gyro] file)",
        )),
        (None, None, Some(file)) => {
            let path = dir.join(file);
            check_sample_path(&path, file, || manifest_loc(&ctx.mt, "samples", "file"))?;
            Ok(Plans::One(ctx.plan(&path, Triads::Both, with_label)?))
        }
        (Some(_), _, Some(_)) | (_, Some(_), Some(_)) => Err(Error::input(
            manifest_loc(&ctx.mt, "samples", "file"),
            "samples.file and a triad's own file are both given: expected either one log (samples.file) or a file per triad ([accel] file, [gyro] file)",
        )),
        (Some(file), None, None) if m.gyro.absent => {
            let path = dir.join(&file);
            check_sample_path(&path, &file, || manifest_loc(&ctx.mt, "accel", "file"))?;
            Ok(Plans::One(ctx.plan(&path, Triads::Both, with_label)?))
        }
        (Some(_), None, None) => Err(Error::input(
            manifest_loc(&ctx.mt, "accel", "file"),
            "[accel] file is given but [gyro] file is not: expected a file for each triad (or samples.file for one log)",
        )),
        (None, Some(_), None) => Err(Error::input(
            manifest_loc(&ctx.mt, "gyro", "file"),
            "[gyro] file is given but [accel] file is not: expected a file for each triad (or samples.file for one log)",
        )),
        (Some(afile), Some(gfile), None) => {
            if m.gyro.absent {
                return Err(Error::input(
                    manifest_loc(&ctx.mt, "gyro", "file"),
                    "[gyro] absent = true but [gyro] file is given: expected one of them",
                ));
            }
            if with_label {
                return Err(Error::input(
                    manifest_loc(&ctx.mt, "samples", "segmentation"),
                    "segmentation = \"column\" reads one file: expected samples.file (not a file per triad)",
                ));
            }
            if m.gyro.output == OutputKind::Increment {
                return Err(Error::input(
                    manifest_loc(&ctx.mt, "gyro", "output"),
                    "gyro increments in a separate file cannot be joined to the accelerometer's time stamps: expected output = \"rate\"",
                ));
            }
            for (which, table) in [(Triads::Accel, "accel"), (Triads::Gyro, "gyro")] {
                if ctx.time_column(which).is_none() {
                    return Err(Error::input(
                        manifest_loc(&ctx.mt, table, "file"),
                        format!("the triads are in separate files, joined on their time stamps: expected a time column for the {table} file ([{table}] time_column or samples.time_column)"),
                    ));
                }
            }
            let apath = dir.join(&afile);
            check_sample_path(&apath, &afile, || manifest_loc(&ctx.mt, "accel", "file"))?;
            let gpath = dir.join(&gfile);
            check_sample_path(&gpath, &gfile, || manifest_loc(&ctx.mt, "gyro", "file"))?;
            Ok(Plans::Split {
                accel: ctx.plan(&apath, Triads::Accel, false)?,
                gyro: ctx.plan(&gpath, Triads::Gyro, false)?,
            })
        }
    }
}

/// One gyro sample of a separate file: time, rate (rad/s).
#[derive(Clone, Copy)]
struct GyroSample {
    t: f64,
    w: [f64; 3],
}

/// The consumer's side of the gyro thread: the two stamps that bracket
/// the current accelerometer stamp.
struct GyroCursor {
    rx: Receiver<Vec<GyroSample>>,
    chunk: Vec<GyroSample>,
    at: usize,
    prev: Option<GyroSample>,
    next: Option<GyroSample>,
    /// Samples pulled so far, and the first and last stamp pulled.
    pulled: u64,
    first_t: Option<f64>,
    last_t: Option<f64>,
}

impl GyroCursor {
    /// A cursor over the chunks of `rx`, its first sample pulled.
    fn new(rx: Receiver<Vec<GyroSample>>) -> GyroCursor {
        let mut cursor = GyroCursor {
            rx,
            chunk: Vec::new(),
            at: 0,
            prev: None,
            next: None,
            pulled: 0,
            first_t: None,
            last_t: None,
        };
        cursor.next = cursor.pull();
        cursor
    }

    fn pull(&mut self) -> Option<GyroSample> {
        while self.at >= self.chunk.len() {
            self.chunk = self.rx.recv().ok()?;
            self.at = 0;
        }
        self.at += 1;
        let g = self.chunk[self.at - 1];
        self.pulled += 1;
        self.first_t.get_or_insert(g.t);
        self.last_t = Some(g.t);
        Some(g)
    }

    /// After `at(t)`: the gyro samples with a stamp below `t` (`strict`)
    /// or at most `t`.
    fn count_before(&self, t: f64, strict: bool) -> u64 {
        match self.next {
            Some(n) if !strict && n.t == t => self.pulled,
            Some(_) => self.pulled - 1,
            None => self.pulled,
        }
    }

    /// The gyro rate at `t` (linear between the bracketing stamps), or
    /// `Err(true)` before the first stamp, `Err(false)` after the last.
    fn at(&mut self, t: f64) -> std::result::Result<[f64; 3], bool> {
        while let Some(n) = self.next {
            if n.t >= t {
                break;
            }
            self.prev = Some(n);
            self.next = self.pull();
        }
        match (self.prev, self.next) {
            (_, Some(n)) if n.t == t => Ok(n.w),
            (Some(p), Some(n)) => {
                let a = (t - p.t) / (n.t - p.t);
                Ok([0, 1, 2].map(|i| p.w[i] + (n.w[i] - p.w[i]) * a))
            }
            (None, Some(_)) => Err(true),
            (_, None) => Err(false),
        }
    }
}

/// Stream the samples of `plans` through `each`, in file order.
fn stream(
    ctx: &Context,
    plans: &Plans,
    fp: &mut Fingerprint,
    progress: &Progress<'_>,
    mut each: impl FnMut(&Sample<'_>) -> Result<()>,
) -> Result<StreamInfo> {
    let mut info = StreamInfo {
        dt_nominal: None,
        rows: 0,
        delivered: 0,
        dropped_before: 0,
        dropped_after: 0,
        last_time: None,
        join: None,
    };
    match plans {
        Plans::One(plan) => stream_one(ctx, plan, fp, progress, &mut each, &mut info)?,
        Plans::Split { accel, gyro } => {
            let gyro_fp = std::thread::scope(|scope| -> Result<u64> {
                let (tx, rx) = sync_channel::<Vec<GyroSample>>(2);
                let reader = scope.spawn(move || read_gyro_file(gyro, ctx, progress, tx));
                let consumed = stream_joined(
                    ctx,
                    accel,
                    GyroCursor::new(rx),
                    fp,
                    progress,
                    &mut each,
                    &mut info,
                );
                match consumed {
                    Ok(()) => reader.join().unwrap_or_else(|_| {
                        Err(Error::Computation(
                            "the gyro reading thread panicked".into(),
                        ))
                    }),
                    Err(e) => {
                        let _ = reader.join();
                        Err(e)
                    }
                }
            })?;
            fp.update(&gyro_fp.to_le_bytes());
            fp.frame_end();
        }
    }
    Ok(info)
}

/// [`stream`] of one file with both triads.
fn stream_one(
    ctx: &Context,
    plan: &FilePlan,
    fp: &mut Fingerprint,
    progress: &Progress<'_>,
    each: &mut impl FnMut(&Sample<'_>) -> Result<()>,
    info: &mut StreamInfo,
) -> Result<()> {
    let mut dec = RowDecoder::new(plan, ctx);
    let mut x = [0.0; CHANNELS];
    read_samples(plan, fp, progress, |block| {
        for (r, line) in block.lines().enumerate() {
            let t = dec.decode(block, r, &mut x)?;
            each(&Sample {
                row: block.first_row + r as u64,
                line,
                t,
                x,
                label: block.label(r),
            })?;
            if t.is_some() {
                info.last_time = t;
            }
        }
        info.rows += block.rows() as u64;
        Ok(())
    })?;
    info.delivered = info.rows;
    info.dt_nominal = dec.dt_nominal;
    Ok(())
}

/// The gyro file of a split layout, read on its own thread: its samples
/// sent in chunks to the join; returns the file's fingerprint.
fn read_gyro_file(
    gyro: &FilePlan,
    ctx: &Context,
    progress: &Progress<'_>,
    tx: std::sync::mpsc::SyncSender<Vec<GyroSample>>,
) -> Result<u64> {
    let mut gfp = Fingerprint::new();
    // The gyro file's nominal interval is its own first
    // step (samples.rate_hz is the accelerometer's).
    let mut dec = RowDecoder::new(gyro, ctx);
    dec.dt_nominal = None;
    let mut x = [0.0; CHANNELS];
    gyro.for_each_block(
        |b| {
            gfp.update(b);
            progress.advance(b.len() as u64);
        },
        |block| {
            let mut chunk = Vec::with_capacity(block.rows());
            for r in 0..block.rows() {
                let t = dec.decode(block, r, &mut x)?.unwrap_or(0.0);
                chunk.push(GyroSample {
                    t,
                    w: [x[0], x[1], x[2]],
                });
            }
            // A closed queue: the consumer stopped on an
            // error of its own, which it reports.
            tx.send(chunk)
                .map_err(|_| Error::Computation("stopped".into()))
        },
    )?;
    gfp.frame_end();
    Ok(gfp.value())
}

/// [`stream`] of a split layout: the accelerometer's rows, each joined
/// with the gyro interpolated at its stamp (rows outside the gyro's span
/// dropped and counted), then the rest of the gyro file read (checked,
/// hashed) and the join's coverage recorded.
fn stream_joined(
    ctx: &Context,
    accel: &FilePlan,
    mut cursor: GyroCursor,
    fp: &mut Fingerprint,
    progress: &Progress<'_>,
    each: &mut impl FnMut(&Sample<'_>) -> Result<()>,
    info: &mut StreamInfo,
) -> Result<()> {
    let mut dec = RowDecoder::new(accel, ctx);
    let mut x = [0.0; CHANNELS];
    // Gyro samples below the first accelerometer stamp and up
    // to the last one: their difference is the gyro rows the
    // join used.
    let (mut a_first, mut a_last) = (None::<f64>, 0.0_f64);
    let (mut g_below, mut g_upto) = (0_u64, 0_u64);
    let consumed = read_samples(accel, fp, progress, |block| {
        for (r, line) in block.lines().enumerate() {
            let t = dec.decode(block, r, &mut x)?.unwrap_or(0.0);
            let joined = cursor.at(t);
            if a_first.is_none() {
                a_first = Some(t);
                g_below = cursor.count_before(t, true);
            }
            a_last = t;
            g_upto = cursor.count_before(t, false);
            match joined {
                Ok(w) => {
                    x[..3].copy_from_slice(&w);
                    each(&Sample {
                        row: block.first_row + r as u64,
                        line,
                        t: Some(t),
                        x,
                        label: None,
                    })?;
                    info.delivered += 1;
                    info.last_time = Some(t);
                }
                Err(true) => info.dropped_before += 1,
                Err(false) => info.dropped_after += 1,
            }
        }
        info.rows += block.rows() as u64;
        Ok(())
    });
    info.dt_nominal = dec.dt_nominal;
    consumed?;
    // Read (check, hash) the rest of the gyro file.
    while cursor.pull().is_some() {}
    info.join = Some(JoinCoverage {
        accel_span: (a_first.unwrap_or(0.0), a_last),
        gyro_span: (cursor.first_t.unwrap_or(0.0), cursor.last_t.unwrap_or(0.0)),
        gyro_rows: cursor.pulled,
        gyro_used: g_upto.saturating_sub(g_below),
    });
    Ok(())
}

/// The share `part / whole` (1 for an empty whole).
fn share(part: u64, whole: u64) -> f64 {
    if whole == 0 {
        1.0
    } else {
        part as f64 / whole as f64
    }
}

/// The likely cause of two time spans of very different lengths: the
/// unit one file's stamps are in when the other's are seconds.
fn likely_unit(ratio: f64) -> &'static str {
    let near = |k: f64| (ratio / k).log10().abs() < 0.5;
    if near(1e3) || near(1e-3) {
        "milliseconds against seconds"
    } else if near(1e6) || near(1e-6) {
        "microseconds against seconds"
    } else if near(1e9) || near(1e-9) {
        "nanoseconds against seconds"
    } else {
        "different clocks or a time offset"
    }
}

/// Refuse a join of split triad files that used less than
/// [`MIN_JOIN_SHARE`] of either file: an error naming both files, their
/// spans, the shares and the likely unit.
fn check_join(ctx: &Context, info: &StreamInfo, plans: &Plans) -> Result<()> {
    let (Plans::Split { accel, gyro }, Some(j)) = (plans, info.join) else {
        return Ok(());
    };
    let a_share = share(info.delivered, info.rows);
    let g_share = share(j.gyro_used, j.gyro_rows);
    if a_share >= MIN_JOIN_SHARE && g_share >= MIN_JOIN_SHARE {
        return Ok(());
    }
    let a_len = j.accel_span.1 - j.accel_span.0;
    let g_len = j.gyro_span.1 - j.gyro_span.0;
    let overlap = (j.accel_span.1.min(j.gyro_span.1) - j.accel_span.0.max(j.gyro_span.0)).max(0.0);
    let n = crate::error::short_number;
    Err(Error::input(
        manifest_loc(&ctx.mt, "gyro", "file"),
        format!(
            "the triad files do not cover the same time: {} spans t = {} … {} and {} spans t = {} … {} (overlap {}); the join would use {} % of the accelerometer's {} rows and {} % of the gyro's {} rows (at least {} % of each is required): likely {} — give both files' time stamps in seconds on one clock",
            accel.sel.path.display(),
            n(j.accel_span.0),
            n(j.accel_span.1),
            gyro.sel.path.display(),
            n(j.gyro_span.0),
            n(j.gyro_span.1),
            n(overlap),
            fixed(100.0 * a_share, 1),
            info.rows,
            fixed(100.0 * g_share, 1),
            j.gyro_rows,
            fixed(100.0 * MIN_JOIN_SHARE, 0),
            likely_unit(if a_len > 0.0 && g_len > 0.0 { g_len / a_len } else { 1.0 }),
        ),
    ))
}

/// The dataset warning about samples of split triad files the join did
/// not use, if any: the overlap of the two time spans and the share of
/// each file used.
fn dropped_warning(info: &StreamInfo, plans: &Plans) -> Option<String> {
    let Plans::Split { accel, gyro } = plans else {
        return None;
    };
    let j = info.join.unwrap_or_default();
    let unused_gyro = j.gyro_rows.saturating_sub(j.gyro_used);
    // One gyro sample on each side may bracket the span without lying in it.
    (info.dropped_before + info.dropped_after > 0 || unused_gyro > 2).then(|| {
        format!(
            "the triad files were joined where their time spans overlap: {} accelerometer sample(s) before the first and {} after the last time stamp of {} were dropped (no gyro rate to join them with); {} of {} kept ({} %), and {} of the gyro's {} rows lie in the accelerometer's span ({} %)",
            info.dropped_before,
            info.dropped_after,
            gyro.sel.path.display(),
            info.delivered,
            accel.sel.path.display(),
            fixed(100.0 * share(info.delivered, info.rows), 1),
            j.gyro_used,
            j.gyro_rows,
            fixed(100.0 * share(j.gyro_used, j.gyro_rows), 1),
        )
    })
}

/// The dataset warning listing the holds the detector rejected (free
/// positions: each one is a position the fit does not get), if any.
fn rejected_warning(det: &Detection) -> Option<String> {
    (!det.rejected.is_empty()).then(|| {
        let list: Vec<String> = det
            .rejected
            .iter()
            .map(|h| h.describe(det.dt_s, det.params.min_static_s))
            .collect();
        format!(
            "the detector rejected {} candidate hold(s) besides the {} positions kept: {}",
            det.rejected.len(),
            det.statics.len(),
            list.join("; ")
        )
    })
}

/// What the continuous layouts return: per procedure step its statistics,
/// the detection (auto), the procedure with its found steps (free
/// positions), dataset warnings.
pub(super) struct Continuous {
    pub(super) collected: Vec<Option<Collected>>,
    pub(super) detection: Option<Detection>,
    pub(super) procedure: Option<Procedure>,
    pub(super) warnings: Vec<String>,
    pub(super) recording: Option<super::Recording>,
}

/// The sample rate from the time stamps: the inverse of the median
/// interval of the first [`super::RATE_PROBE_SAMPLES`] samples of the
/// (accelerometer's) file; `None` without a time column or with fewer
/// than two samples.
pub(super) fn infer_rate(ctx: &Context, dir: &Path) -> Result<Option<f64>> {
    let seg = ctx.manifest.samples.segmentation;
    let plans = plans(ctx, dir, seg == Some(Segmentation::Column))?;
    let plan = plans.main();
    if !plan.has_time {
        return Ok(None);
    }
    let mut stamps: Vec<f64> = Vec::with_capacity(super::RATE_PROBE_SAMPLES);
    let r = plan.for_each_block(
        |_| {},
        |block| {
            for r in 0..block.rows() {
                stamps.push(block.row(r)[0]);
                if stamps.len() >= super::RATE_PROBE_SAMPLES {
                    return Err(Error::Computation(PROBE_DONE.into()));
                }
            }
            Ok(())
        },
    );
    match r {
        Err(Error::Computation(m)) if m == PROBE_DONE => {}
        other => other?,
    }
    let mut dts: Vec<f64> = stamps
        .windows(2)
        .map(|w| w[1] - w[0])
        .filter(|d| d.is_finite() && *d > 0.0)
        .collect();
    if dts.is_empty() {
        return Ok(None);
    }
    dts.sort_by(f64::total_cmp);
    let median = dts[dts.len() / 2];
    Ok(Some(1.0 / median))
}

/// The early stop of [`infer_rate`]'s probe.
const PROBE_DONE: &str = "rate probe complete";

/// One log (or a file per triad) for all steps, cut by explicit ranges, by
/// the detector or by a label column.
pub(super) fn collect(
    ctx: &Context,
    procedure: &Procedure,
    specs: &[Option<&manifest::StepSpec>],
    dir: &Path,
    fp: &mut Fingerprint,
    progress: &Progress<'_>,
) -> Result<Continuous> {
    let seg = ctx
        .manifest
        .samples
        .segmentation
        .unwrap_or(if ctx.manifest.steps.is_empty() {
            Segmentation::Auto
        } else {
            Segmentation::Explicit
        });
    if procedure.free.is_some() && seg != Segmentation::Auto {
        return Err(Error::input(
            manifest_loc(&ctx.mt, "samples", "segmentation"),
            format!(
                "procedure '{}' has free positions, found by the detector: expected segmentation = \"auto\"",
                procedure.name
            ),
        ));
    }
    if seg != Segmentation::Column && ctx.manifest.samples.label_column.is_some() {
        return Err(Error::input(
            manifest_loc(&ctx.mt, "samples", "label_column"),
            "label_column is given but segmentation is not \"column\": expected segmentation = \"column\" or no label_column",
        ));
    }
    let plans = plans(ctx, dir, seg == Segmentation::Column)?;
    let mut out = Continuous {
        collected: Vec::new(),
        detection: None,
        procedure: None,
        warnings: Vec::new(),
        recording: None,
    };
    let info = match seg {
        Segmentation::Explicit => {
            let (c, info) = collect_explicit(ctx, procedure, specs, &plans, fp, progress)?;
            out.collected = c;
            info
        }
        Segmentation::Auto => {
            let (c, det, found, info) = collect_auto(ctx, procedure, &plans, fp, progress)?;
            out.collected = c;
            out.detection = Some(det);
            out.procedure = found;
            info
        }
        Segmentation::Column => {
            let (c, info) = collect_by_label(ctx, procedure, specs, &plans, fp, progress)?;
            out.collected = c;
            info
        }
    };
    check_join(ctx, &info, &plans)?;
    out.warnings.extend(dropped_warning(&info, &plans));
    if let Some(det) = &out.detection {
        out.warnings.extend(det.warnings.iter().cloned());
        if procedure.free.is_some() {
            out.warnings.extend(rejected_warning(det));
        }
    }
    out.recording = plans.main().recording();
    Ok(out)
}

enum RangeSpec {
    Rows(u64, u64),
    Time(f64, f64),
}

/// Per-step accumulation over the stream, with the rows and times seen.
struct Steps {
    accs: Vec<StepAccumulator>,
    first_row: Vec<u64>,
    last_row: Vec<u64>,
    t_first: Vec<f64>,
    t_last: Vec<f64>,
}

impl Steps {
    fn new(n: usize) -> Self {
        Steps {
            accs: (0..n).map(|_| StepAccumulator::new()).collect(),
            first_row: vec![u64::MAX; n],
            last_row: vec![0; n],
            t_first: vec![f64::NAN; n],
            t_last: vec![f64::NAN; n],
        }
    }

    #[inline]
    fn push(&mut self, k: usize, s: &Sample<'_>) {
        self.accs[k].push(&s.x);
        self.first_row[k] = self.first_row[k].min(s.row);
        self.last_row[k] = s.row;
        if let Some(t) = s.t {
            if self.t_first[k].is_nan() {
                self.t_first[k] = t;
            }
            self.t_last[k] = t;
        }
    }

    fn finish(self, path: &Path, dt: Option<f64>) -> Vec<Option<Collected>> {
        let Steps {
            accs,
            first_row,
            last_row,
            t_first,
            t_last,
        } = self;
        accs.into_iter()
            .enumerate()
            .map(|(k, acc)| {
                Some(Collected {
                    stats: acc.finish(),
                    range: [first_row[k], last_row[k] + 1],
                    time: (!t_first[k].is_nan()).then(|| [t_first[k], t_last[k]]),
                    source: path.to_path_buf(),
                    dt,
                })
            })
            .collect()
    }
}

fn collect_explicit(
    ctx: &Context,
    procedure: &Procedure,
    specs: &[Option<&manifest::StepSpec>],
    plans: &Plans,
    fp: &mut Fingerprint,
    progress: &Progress<'_>,
) -> Result<(Vec<Option<Collected>>, StreamInfo)> {
    let mut ranges = Vec::new();
    for (k, step) in procedure.steps.iter().enumerate() {
        let spec = specs[k].ok_or_else(|| missing_step(&ctx.mt, step.label(), procedure))?;
        let r = match (spec.rows, spec.time_s) {
            (Some([a, b]), None) => RangeSpec::Rows(a, b),
            (None, Some([a, b])) => {
                if !plans.main().has_time {
                    return Err(Error::input(
                        step_loc(&ctx.mt, step.label()),
                        format!("step '{}' gives time_s but samples.time_column is not set: expected rows = [start, end] or a time column", step.label()),
                    ));
                }
                if !(a.is_finite() && b.is_finite()) {
                    return Err(Error::input(step_loc(&ctx.mt, step.label()), "time_s must be finite"));
                }
                RangeSpec::Time(a, b)
            }
            _ => {
                return Err(Error::input(
                    step_loc(&ctx.mt, step.label()),
                    format!("step '{}' needs exactly one of rows = [start, end] or time_s = [t0, t1] for explicit segmentation", step.label()),
                ))
            }
        };
        let empty = match r {
            RangeSpec::Rows(a, b) => b <= a,
            RangeSpec::Time(a, b) => b <= a,
        };
        if empty {
            return Err(Error::input(
                step_loc(&ctx.mt, step.label()),
                format!(
                    "step '{}' has an empty range: expected start < end",
                    step.label()
                ),
            ));
        }
        ranges.push(r);
    }
    let k_n = ranges.len();
    let mut steps = Steps::new(k_n);
    // Row-range steps sorted by start, for a sweep.
    let mut order: Vec<usize> = (0..k_n)
        .filter(|&k| matches!(ranges[k], RangeSpec::Rows(..)))
        .collect();
    order.sort_by_key(|&k| match ranges[k] {
        RangeSpec::Rows(a, _) => a,
        RangeSpec::Time(..) => 0,
    });
    let time_steps: Vec<usize> = (0..k_n)
        .filter(|&k| matches!(ranges[k], RangeSpec::Time(..)))
        .collect();
    let mut next = 0usize;
    let mut active: Vec<usize> = Vec::new();
    let info = stream(ctx, plans, fp, progress, |s| {
        let row = s.row;
        while next < order.len() {
            let k = order[next];
            let RangeSpec::Rows(a, _) = ranges[k] else {
                unreachable!()
            };
            if a > row {
                break;
            }
            active.push(k);
            next += 1;
        }
        active.retain(|&k| matches!(ranges[k], RangeSpec::Rows(_, b) if b > row));
        for &k in &active {
            steps.push(k, s);
        }
        if let Some(t) = s.t {
            for &k in &time_steps {
                if let RangeSpec::Time(a, b) = ranges[k] {
                    if t >= a && t < b {
                        steps.push(k, s);
                    }
                }
            }
        }
        Ok(())
    })?;
    let path = &plans.main().sel.path;
    let dt = info.dt_nominal;
    for (k, acc) in steps.accs.iter().enumerate() {
        let label = procedure.steps[k].label();
        match ranges[k] {
            RangeSpec::Rows(_, b) if b > info.rows => {
                return Err(Error::input(
                    step_loc(&ctx.mt, label),
                    format!("the log is shorter than the procedure: step '{label}' needs rows up to {b} but {} has {} data rows (expected every step's range inside the log)", path.display(), info.rows),
                ))
            }
            RangeSpec::Time(_, b) if info.last_time.is_some_and(|lt| b > lt + dt.unwrap_or(0.0) * 1.5) => {
                return Err(Error::input(
                    step_loc(&ctx.mt, label),
                    format!(
                        "the log is shorter than the procedure: step '{label}' needs time up to {b} s but {} ends at {} s (expected every step's range inside the log)",
                        path.display(),
                        info.last_time.unwrap_or(0.0)
                    ),
                ))
            }
            _ => {}
        }
        if acc.count() == 0 {
            return Err(Error::input(
                step_loc(&ctx.mt, label),
                format!(
                    "step '{label}' has no samples in its range: expected a range inside the log"
                ),
            ));
        }
    }
    Ok((steps.finish(path, dt), info))
}

/// Where a step stands in the label column: not seen, in its run, or past
/// it (the 1-based line of its run's last row).
#[derive(Clone, Copy)]
enum Run {
    Unseen,
    Open,
    Closed(u64),
}

/// Column segmentation: every row goes to the step its label maps to.
///
/// Each procedure step takes the rows labelled with its `[[step]]
/// column_label` (default: the step's label). Rows with other labels are
/// skipped. A step without rows is an error naming it and its label; a
/// label whose rows come in two runs (other rows between) is an error at
/// the first row of the second run.
fn collect_by_label(
    ctx: &Context,
    procedure: &Procedure,
    specs: &[Option<&manifest::StepSpec>],
    plans: &Plans,
    fp: &mut Fingerprint,
    progress: &Progress<'_>,
) -> Result<(Vec<Option<Collected>>, StreamInfo)> {
    let plan = plans.main();
    let (Some(label_field), Some(label_ref)) = (plan.sel.label, &ctx.manifest.samples.label_column)
    else {
        return Err(Error::input(
            manifest_loc(&ctx.mt, "samples", "segmentation"),
            "segmentation = \"column\" needs samples.label_column, the column of step labels",
        ));
    };
    let column_name = plan
        .sel
        .column_name(label_field)
        .unwrap_or_else(|| label_ref.to_string());
    let mut file_labels: Vec<String> = Vec::new();
    let mut map: HashMap<String, usize> = HashMap::new();
    for (k, step) in procedure.steps.iter().enumerate() {
        let spec = specs[k];
        let lab = spec
            .and_then(|s| s.column_label.clone())
            .unwrap_or_else(|| step.label().to_string());
        if let Some(&other) = map.get(&lab) {
            return Err(Error::input(
                step_loc(&ctx.mt, step.label()).with_field("step.column_label"),
                format!(
                    "label '{lab}' is mapped to steps '{}' and '{}': expected one step per label",
                    procedure.steps[other].label(),
                    step.label()
                ),
            ));
        }
        map.insert(lab.clone(), k);
        file_labels.push(lab);
    }
    for s in &ctx.manifest.steps {
        if s.rows.is_some() || s.time_s.is_some() || s.file.is_some() {
            return Err(Error::input(
                step_loc(&ctx.mt, &s.label),
                format!(
                    "step '{}' gives rows, time_s or file but segmentation = \"column\": expected only label and column_label",
                    s.label
                ),
            ));
        }
    }
    let mut steps = Steps::new(procedure.steps.len());
    let mut runs = vec![Run::Unseen; procedure.steps.len()];
    let mut last_line = vec![0u64; procedure.steps.len()];
    let mut current: Option<usize> = None;
    // The last label looked up and its step (labels come in runs).
    let mut cache: (String, Option<usize>) = (String::new(), None);
    let path = plan.sel.path.clone();
    let info = stream(ctx, plans, fp, progress, |s| {
        let text = s.label.unwrap_or_default();
        if cache.0 != text {
            cache = (text.to_string(), map.get(text).copied());
        }
        let k = cache.1;
        if k != current {
            if let Some(c) = current {
                runs[c] = Run::Closed(last_line[c]);
            }
            if let Some(k) = k {
                if let Run::Closed(end) = runs[k] {
                    return Err(Error::input(
                        Location::file(&path)
                            .at(s.line, label_field as u64 + 1)
                            .with_field(column_name.as_str()),
                        format!(
                            "label '{text}' (step '{}') starts a second run of rows here, after its first run ended at line {end}: expected each step's rows in one run",
                            procedure.steps[k].label()
                        ),
                    ));
                }
                runs[k] = Run::Open;
            }
            current = k;
        }
        if let Some(k) = k {
            steps.push(k, s);
            last_line[k] = s.line;
        }
        Ok(())
    })?;
    for (k, step) in procedure.steps.iter().enumerate() {
        if matches!(runs[k], Run::Unseen) {
            let loc = match specs[k] {
                Some(_) => step_loc(&ctx.mt, step.label()),
                None => manifest_loc(&ctx.mt, "samples", "label_column"),
            };
            return Err(Error::input(
                loc,
                format!(
                    "step '{}' has no rows: no row of {} has the label '{}' in column '{column_name}' (expected its rows, or a [[step]] column_label naming the file's label)",
                    step.label(),
                    path.display(),
                    file_labels[k]
                ),
            ));
        }
    }
    let dt = info.dt_nominal;
    Ok((steps.finish(&path, dt), info))
}

type AutoResult = (
    Vec<Option<Collected>>,
    Detection,
    Option<Procedure>,
    StreamInfo,
);

/// Automatic segmentation: the detector's static intervals matched to the
/// procedure, or, for free positions, taken as the steps.
fn collect_auto(
    ctx: &Context,
    procedure: &Procedure,
    plans: &Plans,
    fp: &mut Fingerprint,
    progress: &Progress<'_>,
) -> Result<AutoResult> {
    let Some(rate_hz) = ctx.rate_hz else {
        return Err(Error::input(
            Location::file(&ctx.mt.path).with_field("samples.rate_hz"),
            "automatic segmentation needs samples.rate_hz",
        ));
    };
    let dt = 1.0 / rate_hz;
    let params = detect_params(ctx, procedure, rate_hz)?;
    let mut bb = BlockBuilder::new(rate_hz, ctx.gyro_present, &params);
    let mut first_t: Option<f64> = None;
    let mut first_row: Option<u64> = None;
    let mut rate_scale = [1.0; CHANNELS];
    for (c, s) in rate_scale.iter_mut().enumerate() {
        let inc = if c < 3 {
            ctx.gyro.increment
        } else {
            ctx.accel.increment
        };
        if inc {
            *s = rate_hz;
        }
    }
    let info = stream(ctx, plans, fp, progress, |s| {
        if first_row.is_none() {
            first_row = Some(s.row);
            first_t = s.t;
        }
        let mut x = s.x;
        for c in 0..CHANNELS {
            x[c] *= rate_scale[c];
        }
        bb.push(&x);
        Ok(())
    })?;
    let plan = plans.main();
    let path = plan.sel.path.clone();
    let stats = bb.finish();
    if stats.samples() == 0 {
        return Err(Error::input(
            Location::file(&path).line(plan.header_line + 1),
            "the log has no samples: expected data rows after the header",
        ));
    }
    if let Some(t) = params.init_rest_s {
        let log_s = stats.samples() as f64 * dt;
        if t > log_s {
            return Err(Error::input(
                manifest_loc(&ctx.mt, "detect", "init_rest_s"),
                format!(
                    "init_rest_s = {t} s but {} is {log_s} s long: expected the initial rest inside the log",
                    path.display(),
                    log_s = fixed(log_s, 2)
                ),
            ));
        }
    }
    let det = detect::static_intervals(&stats, &params);
    let (located, found) = match &procedure.free {
        None => (
            detect::match_procedure(&det, procedure, &Location::file(&ctx.mt.path))?,
            None,
        ),
        Some(free) => {
            if det.statics.len() < free.min_positions {
                return Err(Error::input(
                    manifest_loc(&ctx.mt, "procedure", "name"),
                    format!(
                        "procedure '{}' needs at least {} static positions but the detector found {} in {}: expected more attitudes held at rest (or a smaller [free] min_positions)",
                        procedure.name,
                        free.min_positions,
                        det.statics.len(),
                        path.display()
                    ),
                ));
            }
            free_steps(&det, procedure)
        }
    };
    let t0 = first_t.unwrap_or(0.0);
    // Detector indices count delivered samples; file rows are offset by
    // the samples dropped before the first (joined files).
    let row0 = first_row.unwrap_or(0);
    let n_steps = found
        .as_ref()
        .map_or(procedure.steps.len(), |p| p.steps.len());
    let mut out: Vec<Option<Collected>> = (0..n_steps).map(|_| None).collect();
    for l in &located {
        let (b0, b1) = l.blocks;
        let m = stats.merged(b0, b1);
        // Back to per-sample units (increments), as the other layouts.
        let mut m_units = m;
        for c in 0..CHANNELS {
            m_units.mean[c] /= rate_scale[c];
            m_units.m2[c] /= rate_scale[c] * rate_scale[c];
        }
        let nb = b1 - b0;
        let groups = nb.clamp(1, 16);
        let per = nb / groups;
        let mut window_means = Vec::new();
        for g in 0..groups {
            let gm = stats.merged(b0 + g * per, b0 + (g + 1) * per);
            let mut w = gm.mean;
            for c in 0..CHANNELS {
                w[c] /= rate_scale[c];
            }
            window_means.push(w);
        }
        out[l.step] = Some(Collected {
            stats: StepStats {
                moments: m_units,
                window_means,
                window_len: per as u64 * stats.block_len,
            },
            range: [row0 + l.start, row0 + l.end],
            time: Some([t0 + l.start as f64 * dt, t0 + (l.end - 1) as f64 * dt]),
            source: path.clone(),
            dt: Some(dt),
        });
    }
    Ok((out, det, found, info))
}

/// The detector's parameters for this dataset: the defaults, holds down to
/// [`detect::FREE_MIN_DWELL_S`] for free positions
/// ([`DetectParams::free_positions`]), and the manifest's `[detect]`
/// (`min_dwell_s`, `init_rest_s`), each checked.
fn detect_params(ctx: &Context, procedure: &Procedure, rate_hz: f64) -> Result<DetectParams> {
    let mut params = if procedure.free.is_some() {
        DetectParams::free_positions()
    } else {
        DetectParams::default()
    };
    let Some(spec) = &ctx.manifest.detect else {
        return Ok(params);
    };
    // Two blocks: the shortest stretch whose mean and noise are judged.
    let block_s = ((params.block_s * rate_hz).round().max(4.0)) / rate_hz;
    let check = |key: &str, v: f64, lo: f64| -> Result<f64> {
        if v.is_finite() && v >= lo && v <= 1e7 {
            Ok(v)
        } else {
            Err(Error::input(
                manifest_loc(&ctx.mt, "detect", key),
                format!(
                    "{key} = {v}: expected a duration from {lo} s (two detector blocks) to 1e7 s"
                ),
            ))
        }
    };
    if let Some(v) = spec.min_dwell_s {
        params.min_static_s = check("min_dwell_s", v, 2.0 * block_s)?;
    }
    if let Some(v) = spec.init_rest_s {
        params.init_rest_s = Some(check("init_rest_s", v, 2.0 * block_s)?);
    }
    Ok(params)
}

/// Free positions: every detected static interval is a step (`pos 01`,
/// …); the face recorded with it is the body axis nearest the measured
/// specific force, not a declared one (the procedure keeps its `free`
/// marker, [`Procedure::declares_faces`]).
fn free_steps(det: &Detection, procedure: &Procedure) -> (Vec<detect::Located>, Option<Procedure>) {
    let mut located = Vec::new();
    let mut steps = Vec::new();
    for (i, s) in det.statics.iter().enumerate() {
        located.push(detect::Located {
            step: i,
            start: s.start,
            end: s.end,
            blocks: s.blocks(),
        });
        steps.push(Step::Static {
            label: free_position_label(i),
            face: s.face,
            table_deg: 0.0,
            dwell_s: None,
        });
    }
    let found = Procedure {
        name: procedure.name.clone(),
        description: procedure.description.clone(),
        steps,
        free: procedure.free.clone(),
    };
    (located, Some(found))
}

/// The sample files of the manifest's continuous layout (for the progress
/// total).
pub(super) fn files(m: &manifest::Manifest) -> Vec<&String> {
    [&m.samples.file, &m.accel.file, &m.gyro.file]
        .into_iter()
        .flatten()
        .collect()
}

/// A recording read sample by sample ([`crate::dataset::for_each_sample`]):
/// where the samples come from and what they are.
#[derive(Debug, Clone)]
pub struct SampleSource {
    /// The file whose rows are the samples (the accelerometer's when the
    /// triads are in separate files).
    pub path: std::path::PathBuf,
    /// Column names in the order gx, gy, gz, ax, ay, az (empty for an
    /// absent gyro).
    pub names: [String; CHANNELS],
    /// The time column's name, when there is one.
    pub time_name: Option<String>,
    /// Whether the recording has gyro data.
    pub gyro_present: bool,
    /// Whether the values are increments per sample (rad, m/s) rather than
    /// rates (rad/s, m/s²).
    pub increment: bool,
    /// `samples.rate_hz`.
    pub rate_hz: Option<f64>,
}

/// One sample of [`crate::dataset::for_each_sample`].
#[derive(Debug)]
pub struct SampleRow<'a> {
    /// Its file.
    pub path: &'a Path,
    /// 1-based line.
    pub line: u64,
    /// Time stamp, s.
    pub t: Option<f64>,
    /// The time column's name.
    pub time_name: Option<&'a str>,
    /// SI values per sample, gx gy gz ax ay az (gyro zeros when absent).
    pub x: [f64; CHANNELS],
}

/// The per-sample callback of [`for_each_sample`].
type EachSample<'f> = &'f mut dyn FnMut(&SampleRow<'_>) -> Result<()>;

pub(super) fn for_each_sample(
    manifest_path: &Path,
    progress: &(dyn Fn(u64, u64) + Sync),
    mut each: Option<EachSample<'_>>,
) -> Result<SampleSource> {
    let r = super::resolve(manifest_path)?;
    let ctx = &r.ctx;
    let m = &ctx.manifest;
    if m.samples.layout != manifest::Layout::Continuous {
        return Err(Error::input(
            manifest_loc(&ctx.mt, "samples", "layout"),
            "the samples are read as one recording: expected layout = \"continuous\" (one log, or a file per triad)",
        ));
    }
    if ctx.gyro_present && ctx.gyro.increment != ctx.accel.increment {
        return Err(Error::input(
            manifest_loc(&ctx.mt, "gyro", "output"),
            "the gyro and the accelerometer differ in output kind: expected both rates or both increments",
        ));
    }
    let plans = plans(ctx, &r.dir, false)?;
    let main = plans.main();
    let mut names = main.names.clone();
    if let Plans::Split { gyro, .. } = &plans {
        names[..3].clone_from_slice(&gyro.names[..3]);
    }
    let source = SampleSource {
        path: main.sel.path.clone(),
        names,
        time_name: main.time_name.clone(),
        gyro_present: ctx.gyro_present,
        increment: ctx.accel.increment,
        rate_hz: ctx.rate_hz,
    };
    let Some(each) = each.as_mut() else {
        return Ok(source);
    };
    let progress = Progress {
        report: Some(progress),
        total: super::file_sizes(m, &r.dir),
        done: std::sync::atomic::AtomicU64::new(0),
    };
    let mut fp = Fingerprint::new();
    let path = source.path.clone();
    let time_name = source.time_name.clone();
    stream(ctx, &plans, &mut fp, &progress, |s| {
        each(&SampleRow {
            path: &path,
            line: s.line,
            t: s.t,
            time_name: time_name.as_deref(),
            x: s.x,
        })
    })?;
    Ok(source)
}

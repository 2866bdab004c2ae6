//! Rewriting a dataset's sample files with every IMU value passed through a
//! per-sample map (what `apply` uses to write a corrected sample log, like
//! imucal's calibrated data frame).
//!
//! The output keeps the input's layout: the same manifest (per-step files,
//! one continuous log, or a file per triad; explicit, automatic or
//! label-column segmentation), the same columns in the same order, the same
//! header, comment lines and time stamps byte for byte, the same units
//! (raw counts stay counts: `raw = SI / (counts_scale × unit) + counts_offset`)
//! and the same compression (gzip when the input was gzip). Only the six IMU
//! cells of each data row change; every other cell (time, labels, other
//! columns) is copied as read. Each file is streamed: memory does not grow
//! with its length.
//!
//! The map receives each row's values as SI rates (`[ωx ωy ωz fx fy fz]`,
//! rad/s and m/s²): a triad of increment outputs is divided by the sample
//! interval (`samples.rate_hz`, else the time column) before the map and
//! multiplied by it after, each triad by its own kind. In a file that holds
//! one triad only (triads in separate files) the other triad's values are
//! zero.
//!
//! A ROS recording (ROS 1, ROS 2, MCAP) is written as one MCAP file,
//! `samples/STEM.mcap`, every topic copied and the Imu topic's six values
//! mapped in place ([`crate::io::ros::rewrite`]); its manifest says
//! `format = "mcap"`.
//!
//! Output files are named `samples/NAME` after their input file's name
//! (numbered when two inputs share a name); the written manifest points at
//! them, names the IMU "… (corrected)", and copies a procedure file given
//! by path as `procedure.toml`.

// Channel-indexed numerics read best with explicit indices.
#![allow(clippy::needless_range_loop)]

use super::accumulate::CHANNELS;
use super::decode::{decode_spec, manifest_delimiter, ChannelDecode};
use super::manifest::{ColumnRef, Layout, Manifest};
use super::{Dataset, ManifestText};
use crate::error::{Error, Location, Result};
use crate::io::text::{self, Delimiter};
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};

/// What [`rewrite_samples`] wrote.
#[derive(Debug, Clone)]
pub struct Rewritten {
    /// The manifest of the rewritten dataset (paths relative to its folder).
    pub manifest: Manifest,
    /// The files written, relative to the output folder, with their data
    /// rows.
    pub files: Vec<(String, u64)>,
    /// The procedure file copied beside the manifest, when the input's
    /// manifest named one by path: (`procedure.toml`, its bytes).
    pub procedure_file: Option<(String, Vec<u8>)>,
}

/// One input file: where it is, which of its fields hold which channel.
struct FileJob {
    source: PathBuf,
    /// Which manifest entry names it.
    key: FileKey,
    /// Field index of each channel present in this file.
    fields: [Option<usize>; CHANNELS],
    /// Field index of its time column.
    time_field: Option<usize>,
}

#[derive(Clone, Copy)]
enum FileKey {
    Step(usize),
    Log,
    Accel,
    Gyro,
}

/// Rewrite every sample file of `ds` into `out_dir` (which must exist and
/// be the caller's staging folder) with `map` applied to each row; return
/// the new manifest.
///
/// # Errors
/// The averages layout (no samples to rewrite); a row that no longer
/// parses (the files changed since `ds` was read); I/O errors reading or
/// writing.
pub fn rewrite_samples(
    ds: &Dataset,
    out_dir: &Path,
    map: &dyn Fn(&mut [f64; CHANNELS]),
) -> Result<Rewritten> {
    let m = &ds.manifest;
    if m.samples.layout == Layout::Averages {
        return Err(Error::input(
            Location::file(&ds.manifest_path).with_field("samples.layout"),
            "an averages dataset has no samples to rewrite: expected per-step or continuous samples",
        ));
    }
    let mt = ManifestText {
        path: ds.manifest_path.clone(),
        text: crate::io::open::read_text(&ds.manifest_path)?,
    };
    let format = m.samples.format.unwrap_or_default();
    if let Some(rec) = &ds.recording {
        return rewrite_recording(ds, rec, out_dir, map);
    }
    if format == super::manifest::SampleFormat::Binary {
        return Err(Error::input(
            super::manifest_loc(&mt, "samples", "format"),
            "the samples are a binary recording: rewriting it is not supported yet (text sample files and ROS recordings are rewritten); expected --averages-only for the corrected step averages",
        ));
    }
    let split = [&m.gyro, &m.accel]
        .iter()
        .any(|c| c.delimiter.is_some() || c.header.is_some() || c.skip_lines.is_some());
    if split || m.samples.skip_lines.is_some_and(|n| n > 0) {
        return Err(Error::input(
            super::manifest_loc(&mt, "samples", "file"),
            "the sample files have a preamble (skip_lines) or per-triad text settings: rewriting them is not supported yet; expected --averages-only for the corrected step averages",
        ));
    }
    let delimiter = manifest_delimiter(m.samples.delimiter.as_deref())
        .map_err(|e| Error::input(Location::file(&ds.manifest_path), e))?;
    let gyro = decode_spec(&m.gyro, true, true, &mt)?;
    let accel = decode_spec(&m.accel, false, true, &mt)?;
    let has_header = m.samples.header.unwrap_or(true);
    let jobs = jobs(ds, delimiter, has_header)?;
    let mut out = m.clone();
    out.imu = format!("{} (corrected)", m.imu);
    let mut files = Vec::new();
    let mut used: Vec<String> = Vec::new();
    // `create_dir`, not `create_dir_all`: `out_dir` (a staging folder) must
    // exist; a writer never brings back one a signal removed.
    match std::fs::create_dir(out_dir.join("samples")) {
        Ok(()) => {}
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {}
        Err(e) => return Err(Error::io(out_dir, e)),
    }
    for job in &jobs {
        let base = job
            .source
            .file_name()
            .map_or_else(|| "samples.csv".into(), |n| n.to_string_lossy().to_string());
        let mut name = format!("samples/{base}");
        let mut k = 2;
        while used.contains(&name) {
            name = format!("samples/{k}-{base}");
            k += 1;
        }
        used.push(name.clone());
        let rows = rewrite_file(
            job,
            &out_dir.join(&name),
            delimiter,
            has_header,
            [gyro, accel],
            m.samples.rate_hz,
            map,
        )?;
        match job.key {
            FileKey::Step(i) => out.steps[i].file = Some(name.clone()),
            FileKey::Log => out.samples.file = Some(name.clone()),
            FileKey::Accel => out.accel.file = Some(name.clone()),
            FileKey::Gyro => out.gyro.file = Some(name.clone()),
        }
        files.push((name, rows));
    }
    let procedure_file = match &m.procedure.path {
        Some(p) => {
            let bytes = crate::io::open::read_all(&ds.dir.join(p))?;
            out.procedure.path = Some("procedure.toml".into());
            Some(("procedure.toml".to_string(), bytes))
        }
        None => None,
    };
    Ok(Rewritten {
        manifest: out,
        files,
        procedure_file,
    })
}

/// A ROS recording rewritten as one MCAP file `samples/STEM.mcap`
/// ([`crate::io::ros::rewrite`]: every topic copied, the Imu topic's six
/// values through `map`), and the manifest that reads it (`format =
/// "mcap"`, the same topic, time source and steps).
fn rewrite_recording(
    ds: &Dataset,
    rec: &super::Recording,
    out_dir: &Path,
    map: &dyn Fn(&mut [f64; CHANNELS]),
) -> Result<Rewritten> {
    let m = &ds.manifest;
    match std::fs::create_dir(out_dir.join("samples")) {
        Ok(()) => {}
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {}
        Err(e) => return Err(Error::io(out_dir, e)),
    }
    let stem = rec
        .file
        .file_stem()
        .map_or_else(|| "recording".into(), |n| n.to_string_lossy().to_string());
    let name = format!("samples/{stem}.mcap");
    let mut each = |x: &mut [f64; CHANNELS]| map(x);
    let done = crate::io::ros::rewrite::rewrite_to_mcap(
        &rec.file,
        rec.format,
        &rec.topic,
        &out_dir.join(&name),
        &mut each,
    )?;
    let mut out = m.clone();
    out.imu = format!("{} (corrected)", m.imu);
    out.samples.format = Some(super::manifest::SampleFormat::Mcap);
    out.samples.file = Some(name.clone());
    out.samples.topic = Some(rec.topic.clone());
    // The reader filled in the Imu's fixed fields; the manifest names none.
    out.gyro.columns.clear();
    out.accel.columns.clear();
    let procedure_file = match &m.procedure.path {
        Some(p) => {
            let bytes = crate::io::open::read_all(&ds.dir.join(p))?;
            out.procedure.path = Some("procedure.toml".into());
            Some(("procedure.toml".to_string(), bytes))
        }
        None => None,
    };
    Ok(Rewritten {
        manifest: out,
        files: vec![(name, done.imu_messages)],
        procedure_file,
    })
}

/// The files to rewrite and their fields.
fn jobs(ds: &Dataset, delimiter: Delimiter, has_header: bool) -> Result<Vec<FileJob>> {
    let m = &ds.manifest;
    let resolve = |path: &Path, c: &ColumnRef| -> Result<usize> {
        match c {
            ColumnRef::Index(i) => Ok(*i),
            ColumnRef::Name(n) => {
                let h = text::read_header(path, delimiter)?;
                h.names.iter().position(|x| x == n).ok_or_else(|| {
                    Error::input(
                        Location::file(path).line(h.line).with_field(n.as_str()),
                        "missing column: the file changed since it was read",
                    )
                })
            }
        }
    };
    let _ = has_header;
    let fields_of = |path: &Path, gyro: bool, accel: bool| -> Result<[Option<usize>; CHANNELS]> {
        let mut f = [None; CHANNELS];
        if gyro && !m.gyro.absent {
            for (a, c) in m.gyro.columns.iter().enumerate().take(3) {
                f[a] = Some(resolve(path, c)?);
            }
        }
        if accel {
            for (a, c) in m.accel.columns.iter().enumerate().take(3) {
                f[3 + a] = Some(resolve(path, c)?);
            }
        }
        Ok(f)
    };
    let time = |path: &Path, own: &Option<ColumnRef>| -> Result<Option<usize>> {
        own.as_ref()
            .or(m.samples.time_column.as_ref())
            .map(|c| resolve(path, c))
            .transpose()
    };
    let mut jobs = Vec::new();
    match m.samples.layout {
        Layout::PerStep => {
            for (i, s) in m.steps.iter().enumerate() {
                if let Some(f) = &s.file {
                    let p = ds.dir.join(f);
                    jobs.push(FileJob {
                        fields: fields_of(&p, true, true)?,
                        time_field: time(&p, &None)?,
                        source: p,
                        key: FileKey::Step(i),
                    });
                }
            }
        }
        Layout::Continuous => match (&m.samples.file, &m.accel.file, &m.gyro.file) {
            (Some(f), _, _) => {
                let p = ds.dir.join(f);
                jobs.push(FileJob {
                    fields: fields_of(&p, true, true)?,
                    time_field: time(&p, &None)?,
                    source: p,
                    key: FileKey::Log,
                });
            }
            (None, Some(a), g) => {
                let p = ds.dir.join(a);
                jobs.push(FileJob {
                    fields: fields_of(&p, false, true)?,
                    time_field: time(&p, &m.accel.time_column)?,
                    source: p,
                    key: FileKey::Accel,
                });
                if let Some(g) = g {
                    let p = ds.dir.join(g);
                    jobs.push(FileJob {
                        fields: fields_of(&p, true, false)?,
                        time_field: time(&p, &m.gyro.time_column)?,
                        source: p,
                        key: FileKey::Gyro,
                    });
                }
            }
            _ => {
                return Err(Error::input(
                    Location::file(&ds.manifest_path).with_field("samples.file"),
                    "a continuous layout needs samples.file or the triads' files",
                ))
            }
        },
        Layout::Averages => unreachable!("refused by the caller"),
    }
    Ok(jobs)
}

/// A data row waiting for its sample interval (increments without a rate:
/// the first row takes the interval to the second).
struct Pending {
    line_no: u64,
    cells: Vec<String>,
    t: Option<f64>,
    /// The row's line end (`\n` or `\r\n`) and a byte-order mark before it.
    eol: &'static str,
    bom: bool,
    /// Comment and blank lines read after it, written after it.
    trailing: Vec<u8>,
}

#[allow(clippy::too_many_arguments)]
fn rewrite_file(
    job: &FileJob,
    target: &Path,
    delimiter: Delimiter,
    has_header: bool,
    decode: [ChannelDecode; 2],
    rate_hz: Option<f64>,
    map: &dyn Fn(&mut [f64; CHANNELS]),
) -> Result<u64> {
    let input = crate::io::open::open(&job.source)?;
    let gzip = input.is_gzip();
    let file = std::fs::File::create(target).map_err(|e| Error::io(target, e))?;
    let mut w: Box<dyn Write> = if gzip {
        Box::new(flate2::write::GzEncoder::new(
            std::io::BufWriter::new(file),
            flate2::Compression::default(),
        ))
    } else {
        Box::new(std::io::BufWriter::new(file))
    };
    let wio = |e: std::io::Error| Error::io(target, e);
    let src = job.source.clone();
    let mut reader = BufReader::new(input);
    let increment = [decode[0].increment, decode[1].increment];
    let dt_nominal = rate_hz.map(|r| 1.0 / r);
    let mut buf = Vec::new();
    let mut line_no = 0u64;
    let mut header_seen = !has_header;
    let mut rows = 0u64;
    let mut pending: Option<Pending> = None;
    let mut prev_t: Option<f64> = None;
    // One data row out: its BOM, the corrected cells, the lines read after it.
    let put = |w: &mut Box<dyn Write>, row: Pending, dt: Option<f64>| -> Result<()> {
        let text = emit(
            job,
            row.cells,
            dt,
            decode,
            map,
            &src,
            row.line_no,
            delimiter,
            row.eol,
        )?;
        if row.bom {
            w.write_all(b"\xEF\xBB\xBF").map_err(wio)?;
        }
        w.write_all(text.as_bytes()).map_err(wio)?;
        w.write_all(&row.trailing).map_err(wio)
    };
    loop {
        buf.clear();
        let n = reader
            .read_until(b'\n', &mut buf)
            .map_err(|e| crate::io::open::read_error(&src, gzip, e))?;
        if n == 0 {
            break;
        }
        line_no += 1;
        let body = trim_line_end(&buf);
        let content = if line_no == 1 {
            body.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(body)
        } else {
            body
        };
        if text::is_comment(content) || !header_seen {
            if !text::is_comment(content) {
                header_seen = true;
            }
            match pending.as_mut() {
                // Kept in place: after the row still waiting for its interval.
                Some(p) => p.trailing.extend_from_slice(&buf),
                None => w.write_all(&buf).map_err(wio)?,
            }
            continue;
        }
        let eol = if buf.ends_with(b"\r\n") {
            "\r\n"
        } else if buf.ends_with(b"\n") {
            "\n"
        } else {
            ""
        };
        let bom = line_no == 1 && body.len() != content.len();
        let line = std::str::from_utf8(content).map_err(|_| {
            Error::input(
                Location::file(&src).line(line_no),
                "not UTF-8 text: the file changed since it was read",
            )
        })?;
        let cells = text::split_cells(line, delimiter)
            .map_err(|(col, msg)| Error::input(Location::file(&src).at(line_no, col), msg))?;
        let t = match job.time_field {
            Some(k) => Some(cell_number(&cells, k, &src, line_no)?),
            None => None,
        };
        let needs_dt = increment.iter().any(|&i| i) && dt_nominal.is_none();
        let dt = if needs_dt {
            if let Some(p) = pending.take() {
                let dt = t.zip(p.t).map(|(b, a)| b - a);
                put(&mut w, p, dt)?;
                rows += 1;
            }
            if prev_t.is_none() {
                pending = Some(Pending {
                    line_no,
                    cells,
                    t,
                    eol,
                    bom,
                    trailing: Vec::new(),
                });
                prev_t = t;
                continue;
            }
            let dt = t.zip(prev_t).map(|(b, a)| b - a);
            prev_t = t;
            dt
        } else {
            dt_nominal
        };
        let row = Pending {
            line_no,
            cells,
            t,
            eol,
            bom,
            trailing: Vec::new(),
        };
        put(&mut w, row, dt)?;
        rows += 1;
    }
    if let Some(p) = pending.take() {
        // A single-row file: no interval to take (an error for increments).
        put(&mut w, p, None)?;
        rows += 1;
    }
    w.flush().map_err(wio)?;
    drop(w);
    Ok(rows)
}

fn trim_line_end(b: &[u8]) -> &[u8] {
    let b = b.strip_suffix(b"\n").unwrap_or(b);
    b.strip_suffix(b"\r").unwrap_or(b)
}

fn cell_number(cells: &[String], k: usize, src: &Path, line_no: u64) -> Result<f64> {
    cells
        .get(k)
        .and_then(|c| crate::io::number::parse_f64(c.trim().as_bytes()))
        .ok_or_else(|| {
            Error::input(
                Location::file(src).at(line_no, k as u64 + 1),
                "not a number: the file changed since it was read",
            )
        })
}

/// One corrected data row, joined with the delimiter, with its line end.
#[allow(clippy::too_many_arguments)]
fn emit(
    job: &FileJob,
    mut cells: Vec<String>,
    dt: Option<f64>,
    decode: [ChannelDecode; 2],
    map: &dyn Fn(&mut [f64; CHANNELS]),
    src: &Path,
    line_no: u64,
    delimiter: Delimiter,
    eol: &str,
) -> Result<String> {
    let mut x = [0.0; CHANNELS];
    for c in 0..CHANNELS {
        if let Some(k) = job.fields[c] {
            let d = decode[c / 3];
            x[c] = (cell_number(&cells, k, src, line_no)? - d.offset) * d.factor;
        }
    }
    let increments = (0..CHANNELS).any(|c| job.fields[c].is_some() && decode[c / 3].increment);
    let dt = if increments {
        Some(dt.filter(|d| d.is_finite() && *d > 0.0).ok_or_else(|| {
            Error::input(
                Location::file(src).line(line_no),
                "increments without a usable sample interval: expected samples.rate_hz or increasing time stamps",
            )
        })?)
    } else {
        None
    };
    // Increment triads as rates over dt, each triad by its own kind.
    let per = |c: usize| -> Option<f64> {
        (job.fields[c].is_some() && decode[c / 3].increment)
            .then_some(dt)
            .flatten()
    };
    for c in 0..CHANNELS {
        if let Some(dt) = per(c) {
            x[c] /= dt;
        }
    }
    map(&mut x);
    for c in 0..CHANNELS {
        if let Some(dt) = per(c) {
            x[c] *= dt;
        }
    }
    for c in 0..CHANNELS {
        if let Some(k) = job.fields[c] {
            let d = decode[c / 3];
            let v = x[c] / d.factor + d.offset;
            if !v.is_finite() {
                return Err(Error::Computation(format!(
                    "{}:{line_no}: the corrected value is not finite",
                    src.display()
                )));
            }
            cells[k] = format!("{v}");
        }
    }
    let sep = match delimiter.byte() {
        Some(b) => (b as char).to_string(),
        None => " ".to_string(),
    };
    let mut line = String::with_capacity(16 * cells.len());
    for (i, c) in cells.iter().enumerate() {
        if i > 0 {
            line.push_str(&sep);
        }
        let needs_quotes = c.contains('"')
            || delimiter.byte().is_some_and(|b| c.as_bytes().contains(&b))
            || (delimiter == Delimiter::Whitespace && (c.contains(' ') || c.contains('\t')))
            || c.is_empty() && delimiter == Delimiter::Whitespace;
        if needs_quotes {
            line.push('"');
            line.push_str(&c.replace('"', "\"\""));
            line.push('"');
        } else {
            line.push_str(c);
        }
    }
    line.push_str(eol);
    Ok(line)
}

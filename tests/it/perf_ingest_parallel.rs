//! Ingest on all cores (issue 22): the step averages do not depend on how
//! many threads parse the blocks — one worker (the sequential path) and
//! several give the same bits on the shipped datasets and on logs with
//! CRLF line ends, a byte-order mark, comment lines, gzip and zstd — and a
//! zstd-compressed sample file is read by its magic bytes like gzip.
//!
//! The reference is the sequential reading of the same bytes (one parsing
//! thread); every value is compared bit for bit (their `Debug` text is
//! the shortest round-trip decimal of each `f64`).

use flate2::read::MultiGzDecoder;
use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use strapcal::dataset::{load, Dataset, LoadOptions};
use strapcal::io::text::with_parse_workers;

/// The shipped simulated datasets (`data/sim/*/*/dataset.toml`).
fn shipped() -> Vec<PathBuf> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("data/sim");
    let mut out = Vec::new();
    for imu in std::fs::read_dir(&root).unwrap().flatten() {
        let Ok(sessions) = std::fs::read_dir(imu.path()) else {
            continue;
        };
        for s in sessions.flatten() {
            let m = s.path().join("dataset.toml");
            if m.is_file() {
                out.push(m);
            }
        }
    }
    out.sort();
    assert!(out.len() >= 4, "shipped datasets: {out:?}");
    out
}

/// Everything of a loaded dataset that comes from the samples: per step
/// the average, σ, static check, magnitudes, sample range and span; the
/// warnings.
fn sample_results(ds: &Dataset) -> String {
    let steps: Vec<String> = ds
        .steps
        .iter()
        .map(|s| {
            format!(
                "{:?} {:?} {:?} {:?} {:?} {:?}",
                s.average,
                s.std_omega_rad_s,
                s.std_f_m_s2,
                s.static_check,
                s.magnitude,
                s.sample_range
            )
        })
        .collect();
    format!("{steps:#?}\n{:?}", ds.warnings)
}

fn load_with(manifest: &Path, workers: usize) -> Dataset {
    with_parse_workers(workers, || {
        load(manifest, &LoadOptions::default())
            .unwrap_or_else(|e| panic!("{}: {e}", manifest.display()))
    })
}

#[test]
fn shipped_datasets_parallel_equals_sequential() {
    for m in shipped() {
        let seq = load_with(&m, 1);
        let expected = sample_results(&seq);
        for workers in [2, 3, 4] {
            let par = load_with(&m, workers);
            assert_eq!(
                sample_results(&par),
                expected,
                "{} with {workers} workers",
                m.display()
            );
            assert_eq!(par.fingerprint(), seq.fingerprint(), "{}", m.display());
        }
    }
}

/// Copy a dataset folder, rewriting every sample file (`.csv` or
/// `.csv.gz`) with `rewrite` applied to its decompressed text.
fn copy_rewritten(src: &Path, dst: &Path, rewrite: &dyn Fn(&[u8]) -> Vec<u8>) {
    std::fs::create_dir_all(dst).unwrap();
    for e in std::fs::read_dir(src).unwrap().flatten() {
        let p = e.path();
        let to = dst.join(e.file_name());
        if p.is_dir() {
            copy_rewritten(&p, &to, rewrite);
            continue;
        }
        let name = e.file_name().to_string_lossy().to_string();
        if name.ends_with(".csv") || name.ends_with(".csv.gz") {
            let raw = std::fs::read(&p).unwrap();
            let text = if raw.starts_with(&[0x1f, 0x8b]) {
                let mut t = Vec::new();
                MultiGzDecoder::new(&raw[..]).read_to_end(&mut t).unwrap();
                t
            } else {
                raw
            };
            std::fs::write(&to, rewrite(&text)).unwrap();
        } else {
            std::fs::copy(&p, &to).unwrap();
        }
    }
}

fn crlf(t: &[u8]) -> Vec<u8> {
    let mut o = Vec::with_capacity(t.len() + t.len() / 20);
    for &b in t {
        if b == b'\n' {
            o.push(b'\r');
        }
        o.push(b);
    }
    o
}

fn bom(t: &[u8]) -> Vec<u8> {
    let mut o = b"\xEF\xBB\xBF".to_vec();
    o.extend_from_slice(t);
    o
}

/// A comment line (`#`, `%` or `//` in turn) and a blank line after every
/// 997th line, and one at the top.
fn comments(t: &[u8]) -> Vec<u8> {
    let mut o = b"# written by the ingest test\n".to_vec();
    for (i, line) in t.split_inclusive(|&b| b == b'\n').enumerate() {
        o.extend_from_slice(line);
        if i % 997 == 996 {
            let c: &[u8] = match (i / 997) % 3 {
                0 => b"# a comment\n\n",
                1 => b"% a comment\n",
                _ => b"  // a comment\n",
            };
            o.extend_from_slice(c);
        }
    }
    o
}

fn gzip(t: &[u8]) -> Vec<u8> {
    let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
    e.write_all(t).unwrap();
    e.finish().unwrap()
}

/// Two zstd frames (the decoder reads concatenated frames, as gzip
/// members).
fn zstd2(t: &[u8]) -> Vec<u8> {
    let cut = t.len() / 2;
    let mut o = zstd::encode_all(&t[..cut], 3).unwrap();
    o.extend(zstd::encode_all(&t[cut..], 3).unwrap());
    o
}

fn plain(t: &[u8]) -> Vec<u8> {
    t.to_vec()
}

/// Each shipped dataset rewritten with CRLF, a BOM, comments, gzip, zstd
/// and all at once: the same step averages as the shipped files (the
/// bytes differ, the numbers do not), one worker or several.
#[test]
fn line_ends_bom_comments_and_compression_give_the_same_averages() {
    type Rewrite = fn(&[u8]) -> Vec<u8>;
    let variants: [(&str, Rewrite); 7] = [
        ("plain", plain),
        ("crlf", crlf),
        ("bom", bom),
        ("comments", comments),
        ("gzip", gzip),
        ("zstd", zstd2),
        ("all", |t| zstd2(&bom(&crlf(&comments(t))))),
    ];
    let tmp = tempfile::tempdir().unwrap();
    for m in shipped() {
        let reference = sample_results(&load_with(&m, 1));
        let dir = m.parent().unwrap();
        for (name, f) in &variants {
            let dst = tmp.path().join(format!(
                "{}-{}",
                dir.file_name().unwrap().to_string_lossy(),
                name
            ));
            copy_rewritten(dir, &dst, f);
            let dm = dst.join("dataset.toml");
            for workers in [1, 2, 4] {
                let got = sample_results(&load_with(&dm, workers));
                assert_eq!(
                    got,
                    reference,
                    "{} {name} with {workers} workers",
                    m.display()
                );
            }
        }
    }
}

/// A corrupt zstd file is bad input naming the file (exit 2 in the CLI),
/// not an I/O failure.
#[test]
fn corrupt_zstd_is_bad_input() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path().join("log.csv");
    let mut z = zstd::encode_all(&b"1,2,3\n".repeat(10_000)[..], 3).unwrap();
    let n = z.len();
    z[n / 2..].iter_mut().for_each(|b| *b ^= 0x5a);
    std::fs::write(&p, &z).unwrap();
    let mut input = strapcal::io::open::open(&p).unwrap();
    assert_eq!(input.compression(), strapcal::io::open::Compression::Zstd);
    let mut out = Vec::new();
    let e = input
        .read_to_end(&mut out)
        .map_err(|e| input.error(e))
        .unwrap_err();
    assert_eq!(e.exit_code(), 2, "{e}");
    let msg = e.to_string();
    assert!(msg.contains("log.csv") && msg.contains("zstd"), "{msg}");
}

//! Ingest CPU per byte (issue 22 item 1): the text reader reuses its byte
//! blocks and value buffers from block to block, reads blocks without
//! zeroing them, divides each number as it is parsed and converts short
//! mantissas without `cvtsi2sd`. None of that may change a value, a line
//! number or which rows are accepted.
//!
//! The reference is outside the reader: every expected value is Rust's
//! own correctly rounded `str::parse::<f64>` of the cell's text as the
//! test wrote it (IEEE 754 round-to-nearest; Clinger 1990), compared bit
//! for bit, so any path of the reader that rounds differently, or reads a
//! stale value out of a reused buffer, fails.

use proptest::prelude::*;
use std::io::Write;
use strapcal::io::text::{for_each_block, parse_bytes, with_parse_workers, Delimiter, Selection};

/// A number's text in one of the shapes IMU logs and other tools write.
fn number_text() -> impl Strategy<Value = String> {
    prop_oneof![
        // The bench's shapes: fixed decimals, signed.
        (any::<i32>(), 0u32..9).prop_map(|(m, k)| format!("{:.*}", k as usize, m as f64 / 1e7)),
        // Exponents, as numpy and C printf write them.
        (
            any::<f64>().prop_filter("finite", |v| v.is_finite()),
            0usize..17
        )
            .prop_map(|(v, k)| format!("{v:.k$e}")),
        (-1e-3f64..1e-3).prop_map(|v| format!("{v:e}")),
        // Shortest round-trip text of any finite double.
        any::<f64>()
            .prop_filter("finite", |v| v.is_finite())
            .prop_map(|v| format!("{v}")),
        // Long mantissas, integers, signs, leading and trailing points.
        "[+-]?[0-9]{1,25}(\\.[0-9]{0,25})?",
        "[+-]?\\.[0-9]{1,12}",
        "[+-]?[0-9]{1,8}\\.",
        "[+-]?[0-9]{1,3}(\\.[0-9]{1,9})?[eE][+-]?[0-9]{1,3}",
    ]
}

/// A cell around a number: plain most of the time, sometimes padded with
/// spaces or quoted.
fn cell_text() -> impl Strategy<Value = (String, String)> {
    let finite = |n: &String| n.parse::<f64>().is_ok_and(f64::is_finite);
    (number_text().prop_filter("finite", finite), 0u8..10).prop_map(|(n, how)| {
        let cell = match how {
            0 => format!("  {n} "),
            1 => format!("\"{n}\""),
            2 => format!(" \"{n}\""),
            _ => n.clone(),
        };
        (n, cell)
    })
}

#[derive(Debug, Clone)]
struct Table {
    delimiter: Delimiter,
    nfields: usize,
    /// Per row: the number texts of its fields.
    rows: Vec<Vec<String>>,
    /// The bytes of the whole text.
    text: Vec<u8>,
    /// 1-based line of each row.
    lines: Vec<u64>,
}

fn table() -> impl Strategy<Value = Table> {
    (
        prop_oneof![
            Just(Delimiter::Comma),
            Just(Delimiter::Semicolon),
            Just(Delimiter::Tab),
            Just(Delimiter::Pipe)
        ],
        1usize..8,
    )
        .prop_flat_map(|(delimiter, nfields)| {
            let row = (
                proptest::collection::vec(cell_text(), nfields),
                0u8..12, // line end and what precedes the row
            );
            (
                Just(delimiter),
                Just(nfields),
                proptest::collection::vec(row, 1..60),
            )
        })
        .prop_map(|(delimiter, nfields, rows)| {
            let d = delimiter.byte().expect("a byte delimiter") as char;
            let mut text = String::new();
            let mut lines = Vec::new();
            let mut line = 0u64;
            let mut numbers = Vec::new();
            for (cells, how) in rows {
                match how {
                    0 => {
                        text.push_str("# a comment\n");
                        line += 1;
                    }
                    1 => {
                        text.push_str("\r\n");
                        line += 1;
                    }
                    _ => {}
                }
                let joined: Vec<&str> = cells.iter().map(|c| c.1.as_str()).collect();
                text.push_str(&joined.join(&d.to_string()));
                text.push_str(if how % 3 == 0 { "\r\n" } else { "\n" });
                line += 1;
                lines.push(line);
                numbers.push(cells.into_iter().map(|c| c.0).collect());
            }
            Table {
                delimiter,
                nfields,
                rows: numbers,
                text: text.into_bytes(),
                lines,
            }
        })
}

fn bits(v: f64) -> u64 {
    v.to_bits()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(400))]

    /// Every selected cell comes back as `str::parse::<f64>` of its text,
    /// bit for bit, on every row shape, for any order of the columns and
    /// with the last line's end missing.
    #[test]
    fn parsed_values_are_std_parse(t in table(), rev in any::<bool>(), cut in any::<bool>()) {
        let mut columns: Vec<usize> = (0..t.nfields).collect();
        if rev {
            columns.reverse();
        }
        let mut text = t.text.clone();
        if cut {
            while matches!(text.last(), Some(b'\n' | b'\r')) {
                text.pop();
            }
        }
        let block = parse_bytes(&text, t.delimiter, t.nfields, &columns).unwrap();
        prop_assert_eq!(block.rows(), t.rows.len());
        let lines: Vec<u64> = block.lines().collect();
        prop_assert_eq!(&lines, &t.lines);
        for (r, row) in t.rows.iter().enumerate() {
            for (slot, &c) in columns.iter().enumerate() {
                let want: f64 = row[c].parse().unwrap();
                prop_assert_eq!(
                    bits(block.row(r)[slot]),
                    bits(want),
                    "row {} column {}: {:?}",
                    r,
                    c,
                    row[c]
                );
            }
        }
    }
}

/// A file of many blocks (several MiB) with every row shape, read through
/// the threaded reader with one and two parsing threads, plain and gzip:
/// the values are `str::parse` of the cells written, the line numbers
/// those written, and a slot that no field fills (a column selected twice,
/// or past the row's end) reads 0 in every block, also from a reused buffer.
#[test]
fn many_blocks_reused_buffers_same_values() {
    let dir = tempfile::tempdir().unwrap();
    let mut text = String::from("\u{feff}# logger\nt,a,b,c\n");
    let mut expect = Vec::new();
    let mut line = 2u64;
    let mut x = 0x9e37_79b9_7f4a_7c15u64;
    let mut next = || {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        x
    };
    for i in 0..120_000u64 {
        let r = next();
        let a = format!("{:.7}", (r % 2_000_001) as f64 / 1e7 - 0.1);
        let b = match r >> 60 {
            0 => format!("{:e}", (r >> 20) as f64 * 1e-12),
            1 => format!("\"{:.3}\"", (r >> 40) as f64 / 7.0),
            2 => format!(" {:.6} ", (r >> 44) as f64 / 3.0),
            _ => format!("{:.6}", 9.81 + (r >> 50) as f64 * 1e-6),
        };
        let c = format!("{}", (r >> 8) as f64 / 1e9);
        let t = format!("{:.3}", i as f64 * 0.005);
        let end = if r & 7 == 0 { "\r\n" } else { "\n" };
        text.push_str(&format!("{t},{a},{b},{c}{end}"));
        line += 1;
        let num = |s: &str| s.trim().trim_matches('"').parse::<f64>().unwrap();
        expect.push((line, [num(&t), num(&a), num(&b), num(&c)]));
        if r & 63 == 1 {
            text.push_str("% note\n\n");
            line += 2;
        }
    }
    let plain = dir.path().join("log.csv");
    std::fs::write(&plain, text.as_bytes()).unwrap();
    let gz = dir.path().join("log.csv.gz");
    let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
    e.write_all(text.as_bytes()).unwrap();
    std::fs::write(&gz, e.finish().unwrap()).unwrap();
    assert!(text.len() > 5 << 20, "several blocks: {}", text.len());
    for path in [&plain, &gz] {
        let header = strapcal::io::text::read_header(path, Delimiter::Comma).unwrap();
        assert_eq!(header.line, 2);
        for workers in [1, 2] {
            // Dense: every slot filled (reordered columns).
            let sel = Selection::new(path, Delimiter::Comma, header.clone(), vec![3, 0, 2, 1]);
            let got = read(&sel, workers);
            assert_eq!(got.len(), expect.len());
            for (k, ((gl, gv), (el, ev))) in got.iter().zip(&expect).enumerate() {
                assert_eq!(gl, el, "row {k} of {path:?}");
                let want = [ev[3], ev[0], ev[2], ev[1]];
                assert_eq!(
                    gv.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                    want.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                    "row {k} of {path:?}, {workers} worker(s)"
                );
            }
            // Not dense: column 1 twice (slot 0 never filled), so the
            // reader must not leave a reused buffer's old values there.
            let sel = Selection::new(path, Delimiter::Comma, header.clone(), vec![1, 1, 2]);
            let got = read(&sel, workers);
            assert_eq!(got.len(), expect.len());
            for (k, ((_, gv), (_, ev))) in got.iter().zip(&expect).enumerate() {
                assert_eq!(gv[0].to_bits(), 0.0f64.to_bits(), "row {k}");
                assert_eq!(gv[1].to_bits(), ev[1].to_bits(), "row {k}");
                assert_eq!(gv[2].to_bits(), ev[2].to_bits(), "row {k}");
            }
        }
    }
}

fn read(sel: &Selection, workers: usize) -> Vec<(u64, Vec<f64>)> {
    let mut out = Vec::new();
    with_parse_workers(workers, || {
        for_each_block(
            sel,
            |_| {},
            |b| {
                for (r, line) in b.lines().enumerate() {
                    out.push((line, b.row(r).to_vec()));
                }
                Ok(())
            },
        )
    })
    .unwrap();
    out
}

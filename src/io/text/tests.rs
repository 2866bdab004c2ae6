use super::*;
use crate::error::Result;
use std::io::Write;
use std::path::{Path, PathBuf};

fn write(dir: &Path, name: &str, text: &[u8]) -> PathBuf {
    let p = dir.join(name);
    std::fs::File::create(&p).unwrap().write_all(text).unwrap();
    p
}

fn gzip(text: &[u8]) -> Vec<u8> {
    let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
    e.write_all(text).unwrap();
    e.finish().unwrap()
}

fn read_all(path: &Path, delimiter: Delimiter, cols: &[&str]) -> Result<Vec<Vec<f64>>> {
    let header = read_header(path, delimiter)?;
    let columns = cols
        .iter()
        .map(|c| header.names.iter().position(|n| n == c).unwrap())
        .collect();
    let sel = Selection::new(path, delimiter, header, columns);
    let mut rows = Vec::new();
    for_each_block(
        &sel,
        |_| {},
        |b| {
            for r in 0..b.rows() {
                rows.push(b.row(r).to_vec());
            }
            Ok(())
        },
    )?;
    Ok(rows)
}

#[test]
fn reads_selected_columns_in_order() {
    let d = tempfile::tempdir().unwrap();
    let p = write(
        d.path(),
        "a.csv",
        b"# comment\nt, a ,b\n0,1.5,2\n\n1, -3e2 ,4\r\n2,5,6",
    );
    let rows = read_all(&p, Delimiter::Comma, &["b", "a"]).unwrap();
    assert_eq!(
        rows,
        vec![vec![2.0, 1.5], vec![4.0, -300.0], vec![6.0, 5.0]]
    );
}

#[test]
fn one_rule_for_comments_bom_quotes_crlf_and_gzip() {
    let d = tempfile::tempdir().unwrap();
    let text = b"\xEF\xBB\xBF# made by a logger\r\n% matlab\r\n  // c++\r\n\"t\" ,\"ax\"\r\n0,\"1.5\"\r\n  # x\r\n1 ,\t2.5\r\n%\r\n2,3\r\n";
    let want = vec![vec![0.0, 1.5], vec![1.0, 2.5], vec![2.0, 3.0]];
    // Plain, gzip named .csv, gzip named .gz: all the same.
    let plain = write(d.path(), "plain.csv", text);
    let renamed = write(d.path(), "renamed.csv", &gzip(text));
    let gz = write(d.path(), "log.csv.gz", &gzip(text));
    for p in [&plain, &renamed, &gz] {
        let h = read_header(p, Delimiter::Comma).unwrap();
        assert_eq!(h.names, ["t", "ax"]);
        assert_eq!(h.line, 4);
        assert_eq!(read_all(p, Delimiter::Comma, &["t", "ax"]).unwrap(), want);
    }
    // Line numbers survive comments: the bad cell is on line 9.
    let bad = write(
        d.path(),
        "bad.csv",
        b"\xEF\xBB\xBF# c\nt,ax\n0,1\n% c\n// c\n1,2\n#\n\n2,zz\n",
    );
    let e = read_all(&bad, Delimiter::Comma, &["ax"]).unwrap_err();
    assert!(e.to_string().contains("bad.csv:9:2: field 'ax'"), "{e}");
}

#[test]
fn headerless_files_by_index() {
    let d = tempfile::tempdir().unwrap();
    let p = write(d.path(), "h.txt", b"# no header\n1 2 3\n  4\t5 6\n");
    let sel = Selection::headerless(&p, Delimiter::Whitespace, 3, vec![2, 0]);
    let mut rows = Vec::new();
    let mut lines = Vec::new();
    for_each_block(
        &sel,
        |_| {},
        |b| {
            lines.extend(b.lines());
            for r in 0..b.rows() {
                rows.push(b.row(r).to_vec());
            }
            Ok(())
        },
    )
    .unwrap();
    assert_eq!(rows, vec![vec![3.0, 1.0], vec![6.0, 4.0]]);
    assert_eq!(lines, vec![2, 3]);
    let p = write(d.path(), "r.txt", b"1 2 3\n4 5\n");
    let sel = Selection::headerless(&p, Delimiter::Whitespace, 3, vec![0]);
    let e = for_each_block(&sel, |_| {}, |_| Ok(())).unwrap_err();
    assert!(
        e.to_string().contains(
            "r.txt:2:3: field 'column 3': row has 2 field(s): expected 3 as in the first line"
        ),
        "{e}"
    );
}

#[test]
fn whitespace_delimited() {
    let d = tempfile::tempdir().unwrap();
    let p = write(d.path(), "a.txt", b"t x y\n  1   2\t3\n4 5 6\n");
    let rows = read_all(&p, Delimiter::Whitespace, &["t", "y"]).unwrap();
    assert_eq!(rows, vec![vec![1.0, 3.0], vec![4.0, 6.0]]);
}

#[test]
fn errors_name_line_and_column() {
    let d = tempfile::tempdir().unwrap();
    let p = write(d.path(), "a.csv", b"t,a\n0,1\n\n1,x\n");
    let e = read_all(&p, Delimiter::Comma, &["t", "a"]).unwrap_err();
    let s = e.to_string();
    assert!(s.contains("a.csv:4:2: field 'a'"), "{s}");
    let p = write(d.path(), "b.csv", b"t,a\n0,1\n1\n");
    let s = read_all(&p, Delimiter::Comma, &["t"])
        .unwrap_err()
        .to_string();
    assert!(s.contains("b.csv:3:"), "{s}");
    let p = write(d.path(), "c.csv", b"t,a\n0,inf\n");
    let s = read_all(&p, Delimiter::Comma, &["a"])
        .unwrap_err()
        .to_string();
    assert!(s.contains("c.csv:2:2") && s.contains("not finite"), "{s}");
}

#[test]
fn long_lines_are_refused_with_their_line_number() {
    let d = tempfile::tempdir().unwrap();
    let mut text = b"t,a\n0,1\n1,2\n".to_vec();
    text.extend(std::iter::repeat_n(b'7', MAX_LINE_BYTES + 10));
    text.extend_from_slice(b",1\n2,3\n");
    let p = write(d.path(), "long.csv", &text);
    let e = read_all(&p, Delimiter::Comma, &["a"])
        .unwrap_err()
        .to_string();
    assert!(e.contains("long.csv:4: line longer than 1 MiB"), "{e}");
    // In the header too.
    let mut text = b"# c\n".to_vec();
    text.extend(std::iter::repeat_n(b'a', MAX_LINE_BYTES + 10));
    let p = write(d.path(), "longh.csv", &text);
    let e = read_header(&p, Delimiter::Comma).unwrap_err().to_string();
    assert!(e.contains("longh.csv:2: line longer than 1 MiB"), "{e}");
    // Exactly at the limit is fine, across a block boundary.
    let mut text = b"a\n".to_vec();
    text.extend(std::iter::repeat_n(b'0', BLOCK_BYTES - 10));
    text.push(b'\n');
    text.extend(std::iter::repeat_n(b'0', MAX_LINE_BYTES - 1));
    text.extend_from_slice(b"5\n");
    let p = write(d.path(), "edge.csv", &text);
    let rows = read_all(&p, Delimiter::Comma, &["a"]).unwrap();
    assert_eq!(rows.len(), 2);
    assert_eq!(rows[1], vec![5.0]);
}

#[test]
fn cells_split_by_the_format_rules() {
    let s = |l: &str, d| split_cells(l, d).unwrap();
    assert_eq!(s(" a , \"b,c\" ,d", Delimiter::Comma), ["a", "b,c", "d"]);
    assert_eq!(s("50°27'00\",x", Delimiter::Comma), ["50°27'00\"", "x"]);
    assert_eq!(
        s("\"say \"\"hi\"\"\";2", Delimiter::Semicolon),
        ["say \"hi\"", "2"]
    );
    assert_eq!(s("a,,b,", Delimiter::Comma), ["a", "", "b", ""]);
    assert_eq!(s("  a \t b  ", Delimiter::Whitespace), ["a", "b"]);
    assert_eq!(s("a\t\tb", Delimiter::Tab), ["a", "", "b"]);
    assert_eq!(s("", Delimiter::Comma), Vec::<String>::new());
    assert!(split_cells("\"open,b", Delimiter::Comma).is_err());
    assert!(split_cells("\"a\"b,c", Delimiter::Comma).is_err());
    assert_eq!(Delimiter::detect(b"a;b"), Delimiter::Semicolon);
    assert_eq!(Delimiter::detect(b"a\tb"), Delimiter::Tab);
    assert_eq!(Delimiter::detect(b"a b\tc"), Delimiter::Whitespace);
    assert!(is_comment(b"  // x") && is_comment(b"%") && is_comment(b" \r\n"));
    assert!(!is_comment(b"/5") && !is_comment(b"-1"));
}

#[test]
fn block_lines_walk_the_skipped_lines() {
    let block = parse_bytes(b"1\n#\n\n2\n3\n%\n4\n", Delimiter::Comma, 1, &[0]).unwrap();
    let lines: Vec<u64> = block.lines().collect();
    assert_eq!(lines, vec![1, 4, 5, 7]);
    assert!((0..block.rows()).all(|r| block.line_of(r) == lines[r]));
}

#[test]
fn many_blocks_keep_order_and_line_numbers() {
    let d = tempfile::tempdir().unwrap();
    let mut text = String::from("i,v\n");
    let n = 300_000;
    for i in 0..n {
        text.push_str(&format!("{i},{}.25\n", i % 97));
    }
    text.push_str("300000,oops\n");
    let p = write(d.path(), "big.csv", text.as_bytes());
    let s = read_all(&p, Delimiter::Comma, &["i"]).unwrap();
    assert_eq!(s.len(), n + 1);
    assert!(s.iter().enumerate().all(|(k, r)| r[0] == k as f64));
    let e = read_all(&p, Delimiter::Comma, &["i", "v"])
        .unwrap_err()
        .to_string();
    assert!(e.contains(&format!("big.csv:{}:2", n + 2)), "{e}");
}

#[test]
fn log_layout_detection() {
    let d = tempfile::tempdir().unwrap();
    // Headerless with an increasing first column: time.
    let mut text = String::from("% exported\n");
    for i in 0..10 {
        text.push_str(&format!("{}\t{}\t{}\n", i as f64 * 0.1, i, 2 * i));
    }
    let p = write(d.path(), "l.tsv", text.as_bytes());
    let spec = ColumnSpec {
        columns: None,
        time: TimeColumn::Auto,
        max_values: 2,
    };
    let mut seen = Vec::new();
    let (layout, rows) = read_log(
        &p,
        &spec,
        |_, line, t, v| {
            seen.push((line, t, v.to_vec()));
            Ok(())
        },
        |_| {},
    )
    .unwrap();
    assert_eq!(rows, 10);
    assert_eq!(layout.delimiter, Delimiter::Tab);
    assert_eq!(layout.time, Some((0, "column 1".into())));
    assert_eq!(seen[3], (5, Some(0.30000000000000004), vec![3.0, 6.0]));
    // A quoted header; columns by name, time by name.
    let p = write(
        d.path(),
        "q.csv",
        b"\"time\",\"gx\",\"ax\"\n0,1,2\n1,3,4\n2,5,6\n",
    );
    let spec = ColumnSpec {
        columns: Some(vec!["ax".into()]),
        time: TimeColumn::Auto,
        max_values: 6,
    };
    let mut vals = Vec::new();
    let (layout, _) = read_log(
        &p,
        &spec,
        |_, _, t, v| {
            vals.push((t.unwrap(), v[0]));
            Ok(())
        },
        |_| {},
    )
    .unwrap();
    assert_eq!(
        layout.header.as_deref(),
        Some(&["time".to_string(), "gx".into(), "ax".into()][..])
    );
    assert_eq!(vals, vec![(0.0, 2.0), (1.0, 4.0), (2.0, 6.0)]);
    // A missing column names the file, the header line and the key.
    let spec = ColumnSpec {
        columns: Some(vec!["gz".into()]),
        ..spec
    };
    let e = read_log(&p, &spec, |_, _, _, _| Ok(()), |_| {})
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("q.csv:1: field 'gz': column 'gz' not found"),
        "{e}"
    );
}

//! Property tests of ingest invariants: the means and standard deviations
//! of a step agree with a naive two-pass computation on the same decimal
//! values, and do not depend on the column order of the file, on CRLF line
//! ends or on comment lines.

use proptest::prelude::*;
use strapcal::dataset::{load, LoadOptions};

fn write_dataset(
    dir: &std::path::Path,
    rows: &[[f64; 6]],
    order: &[usize],
    crlf: bool,
    comments: bool,
) {
    let names = ["gx", "gy", "gz", "ax", "ay", "az"];
    let eol = if crlf { "\r\n" } else { "\n" };
    let mut csv = String::new();
    let header: Vec<&str> = order.iter().map(|&i| names[i]).collect();
    csv.push_str(&header.join(","));
    csv.push_str(eol);
    for (k, r) in rows.iter().enumerate() {
        if comments && k % 97 == 5 {
            csv.push_str("# a comment line");
            csv.push_str(eol);
        }
        let cells: Vec<String> = order.iter().map(|&i| format!("{}", r[i])).collect();
        csv.push_str(&cells.join(","));
        csv.push_str(eol);
    }
    std::fs::write(dir.join("s.csv"), csv).unwrap();
    std::fs::write(
        dir.join("p.toml"),
        "name = \"one\"\n[[step]]\nkind = \"static\"\nlabel = \"s\"\nface = \"+z\"\n",
    )
    .unwrap();
    std::fs::write(
        dir.join("dataset.toml"),
        "format_version = 1\nimu = \"p\"\n[site]\n[procedure]\npath = \"p.toml\"\n\
         [gyro]\noutput = \"rate\"\nunit = \"rad/s\"\ncolumns = [\"gx\", \"gy\", \"gz\"]\n\
         [accel]\noutput = \"rate\"\nunit = \"m/s2\"\ncolumns = [\"ax\", \"ay\", \"az\"]\n\
         [samples]\nrate_hz = 100.0\nlayout = \"per-step\"\n[[step]]\nlabel = \"s\"\nfile = \"s.csv\"\n",
    )
    .unwrap();
}

fn rows_strategy() -> impl Strategy<Value = Vec<[f64; 6]>> {
    prop::collection::vec(
        (
            -1e-3..1e-3f64,
            -1e-3..1e-3f64,
            -1e-3..1e-3f64,
            -0.2..0.2f64,
            -0.2..0.2f64,
            9.7..9.9f64,
        )
            .prop_map(|(a, b, c, d, e, f)| [a, b, c, d, e, f]),
        2..1500,
    )
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]
    #[test]
    fn statistics_match_two_pass_and_ignore_layout(rows in rows_strategy(), seed in 0u64..720, crlf: bool, comments: bool) {
        // A permutation of the six columns from the seed (Lehmer code).
        let mut pool: Vec<usize> = (0..6).collect();
        let mut order = Vec::new();
        let mut k = seed as usize;
        for radix in (1..=6).rev() {
            order.push(pool.remove(k % radix));
            k /= radix;
        }
        let d1 = tempfile::tempdir().unwrap();
        write_dataset(d1.path(), &rows, &[0, 1, 2, 3, 4, 5], false, false);
        let d2 = tempfile::tempdir().unwrap();
        write_dataset(d2.path(), &rows, &order, crlf, comments);
        let opts = LoadOptions { strict: false, ..Default::default() };
        let a = load(d1.path(), &opts).unwrap();
        let b = load(d2.path(), &opts).unwrap();
        let (sa, sb) = (&a.steps[0], &b.steps[0]);
        // Layout does not change a single bit.
        prop_assert_eq!(&sa.average, &sb.average);
        prop_assert_eq!(sa.std_f_m_s2, sb.std_f_m_s2);
        // Two-pass reference on the values as written ("{}" round-trips f64).
        let n = rows.len() as f64;
        for c in 0..6 {
            let mean = rows.iter().map(|r| r[c]).sum::<f64>() / n;
            let var = rows.iter().map(|r| (r[c] - mean).powi(2)).sum::<f64>() / (n - 1.0);
            let (got_mean, got_std) = if c < 3 {
                (sa.average.omega_rad_s[c], sa.std_omega_rad_s.unwrap()[c])
            } else {
                (sa.average.f_m_s2[c - 3], sa.std_f_m_s2.unwrap()[c - 3])
            };
            prop_assert!((got_mean - mean).abs() <= 1e-13 * mean.abs().max(1e-3), "c{} {} vs {}", c, got_mean, mean);
            prop_assert!((got_std - var.sqrt()).abs() <= 1e-9 * var.sqrt() + 1e-15, "c{} σ {} vs {}", c, got_std, var.sqrt());
        }
        prop_assert_eq!(sa.average.count, rows.len() as u64);
    }
}

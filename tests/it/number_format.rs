//! The one number formatter (`strapcal::io::number_format`), every style,
//! against strings computed independently from the documented rules by
//! `tests/reference/number_format.py` (Python's `format`, correctly rounded
//! from the exact binary value like Rust's; exponents rewritten to Rust's
//! `e-5` form) and committed as `tests/reference/number_format.tsv`. The
//! values sit at and around every threshold of the rules (1e-3, 1e4, 1e5,
//! 1e6), both signs, zero, and the non-finite ones. Exact string equality:
//! a formatter's output is part of shipped bytes (the report examples, the
//! calibration files' messages), so there is no tolerance.

use crate::support::root;
use strapcal::io::number_format::{
    compact, exponent, exponent_signed, fixed, fixed_opt, fixed_signed, scientific, short, sigma,
    signed, signed_opt, unsigned, unsigned_opt,
};

fn value(s: &str) -> Option<f64> {
    (s != "none").then(|| s.parse().expect("a number written by repr"))
}

#[test]
fn every_style_prints_what_the_reference_script_prints() {
    let path = root().join("tests/reference/number_format.tsv");
    let text = std::fs::read_to_string(&path).unwrap();
    let mut checked = 0;
    for (i, line) in text.lines().enumerate() {
        if line.starts_with('#') {
            continue;
        }
        let f: Vec<&str> = line.split('\t').collect();
        let [style, decimals, v, expected] = f[..] else {
            panic!("{}:{}: four tab-separated fields", path.display(), i + 1);
        };
        let d: usize = decimals.parse().unwrap();
        let x = value(v);
        let got = match (style, x) {
            ("fixed", Some(x)) => fixed(x, d),
            ("signed", Some(x)) => signed(x),
            ("unsigned", Some(x)) => unsigned(x),
            ("sigma", Some(x)) => sigma(x),
            ("compact", Some(x)) => compact(x),
            ("short", Some(x)) => short(x),
            ("scientific", Some(x)) => scientific(x),
            ("fixed_signed", Some(x)) => fixed_signed(x, d),
            ("exponent", Some(x)) => exponent(x, d),
            ("exponent_signed", Some(x)) => exponent_signed(x, d),
            ("fixed_opt", x) => fixed_opt(x, d),
            ("signed_opt", x) => signed_opt(x),
            ("unsigned_opt", x) => unsigned_opt(x),
            _ => panic!("{}:{}: unknown style {style}", path.display(), i + 1),
        };
        assert_eq!(got, expected, "{style}({v}, {d}) at line {}", i + 1);
        // The optional forms of a present value print what the plain ones do.
        match style {
            "fixed" => assert_eq!(fixed_opt(x, d), got),
            "signed" => assert_eq!(signed_opt(x), got),
            "unsigned" => assert_eq!(unsigned_opt(x), got),
            _ => {}
        }
        checked += 1;
    }
    assert!(checked > 1000, "only {checked} reference lines");
}

//! The one number formatter (`strapcal::io::number_format`) against the
//! report's own three (`report::{num, sig, sig_plain}`), which must print
//! the same bytes until the report is routed through the module: the
//! report's renderings are part of `docs/report-example*`, and a change in
//! either formatter that the other does not follow would change shipped
//! bytes. Expected values here are the other formatter's output (two
//! implementations, one rule); the module's own examples are checked
//! against Python's `format` in its unit tests.

use strapcal::io::number_format::{fixed_opt, signed_opt, unsigned_opt};
use strapcal::report::{num, sig, sig_plain};

/// Values at and around every threshold of the rules (1e-3, 1e5, 1e6),
/// both signs, zero, and the non-finite ones.
fn values() -> Vec<Option<f64>> {
    let mut v = vec![
        None,
        Some(f64::NAN),
        Some(f64::INFINITY),
        Some(f64::NEG_INFINITY),
    ];
    for x in [
        0.0,
        -0.0,
        1e-3,
        9.999e-4,
        0.1234567,
        1.0,
        12.3456789,
        99999.5,
        1e5,
        999_999.9,
        1e6,
        3.2e7,
        1e-12,
        2.5e-5,
        0.5,
        123_456.789,
    ] {
        v.push(Some(x));
        v.push(Some(-x));
    }
    v
}

#[test]
fn report_formatters_print_what_the_module_prints() {
    for v in values() {
        for d in [0, 2, 3, 6] {
            assert_eq!(num(v, d), fixed_opt(v, d), "num({v:?}, {d})");
        }
        assert_eq!(sig(v), signed_opt(v), "sig({v:?})");
        assert_eq!(sig_plain(v), unsigned_opt(v), "sig_plain({v:?})");
    }
}

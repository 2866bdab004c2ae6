//! The one decimal-number parser of the text readers: a SWAR fast path for
//! the short numbers IMU logs are made of, and Rust's own correctly rounded
//! `str::parse::<f64>` for everything else.
//!
//! # Grammar
//! Exactly the grammar of `str::parse::<f64>`:
//!
//! ```text
//! number   ::= sign? ( "inf" | "infinity" | "nan" | decimal )   (words case-insensitive)
//! decimal  ::= ( digit+ | digit+ "." digit* | digit* "." digit+ ) exponent?
//! exponent ::= ( "e" | "E" ) sign? digit+
//! sign     ::= "+" | "-"
//! ```
//!
//! [`parse_f64`] accepts a byte string if and only if `str::parse::<f64>`
//! does, and then returns the identical `f64` bits (NaN and its sign
//! included: the words go to `str::parse` itself). [`parse_number`] parses the longest prefix
//! that matches the grammar, for scanning a cell in a line without copying
//! it. Whether NaN and infinities are acceptable values is the caller's rule
//! (the readers reject them: [`parse_finite`]).
//!
//! # Fast paths (all correctly rounded)
//! * `[-+]ddd.ddd` with at most 8 digits and 17 readable bytes: two 8-byte
//!   loads, the point squeezed out, eight digits converted at once.
//! * `[-+]digits[.digits][e[-+]digits]` with at most 19 significant digits,
//!   a mantissa `m ≤ 2⁵³` and a decimal exponent `e` with `|e| ≤ 22`: the
//!   value is `m · 10^e` or `m / 10^-e`, one IEEE operation on two exactly
//!   representable numbers, hence correctly rounded (Clinger 1990).
//!
//! Everything else (long mantissas, large exponents, `inf`, `nan`) is
//! handed to `str::parse::<f64>` (Eisel–Lemire with a big-decimal fallback),
//! also correctly rounded, so every path gives the same bits.

/// Parse the whole of `s` as a number (see the module documentation).
/// `None` when `s` is not exactly one number (no spaces either).
#[inline]
pub fn parse_f64(s: &[u8]) -> Option<f64> {
    match parse_number(s) {
        Some((v, len)) if len == s.len() => Some(v),
        _ => None,
    }
}

/// [`parse_f64`], rejecting NaN and infinities.
#[inline]
pub fn parse_finite(s: &[u8]) -> Option<f64> {
    parse_f64(s).filter(|v| v.is_finite())
}

/// Parse the number at the start of `s`; returns the value and the bytes
/// consumed (the longest prefix matching the grammar), `None` when `s`
/// does not start with a number.
#[inline]
pub fn parse_number(s: &[u8]) -> Option<(f64, usize)> {
    parse_split(s).map(|(v, d, len)| (v / d, len))
}

/// [`parse_number`] without its final division: `(numerator, divisor,
/// length)`, the value being `numerator / divisor` (one correctly rounded
/// division; the divisor is 1 outside the negative-exponent fast path).
/// (The text reader divides at once: a deferred pass over a block of
/// divisors measured slower.)
#[inline(always)]
pub fn parse_split(s: &[u8]) -> Option<(f64, f64, usize)> {
    if s.len() >= 17 {
        if let Some(r) = parse_short(s) {
            return Some(r);
        }
    }
    parse_general(s)
}

/// Powers of ten as integers, for appending `k` digits to a mantissa.
const POW10_U64: [u64; 9] = [
    1,
    10,
    100,
    1_000,
    10_000,
    100_000,
    1_000_000,
    10_000_000,
    100_000_000,
];

/// Exact powers of ten representable in an `f64`.
const POW10: [f64; 23] = [
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16,
    1e17, 1e18, 1e19, 1e20, 1e21, 1e22,
];

/// Value of eight ASCII digits in a little-endian word, first digit in the
/// lowest byte (Lemire's `parse_eight_digits_unrolled`).
#[inline(always)]
fn eight_digits(v: u64) -> u64 {
    const MASK: u64 = 0x0000_00ff_0000_00ff;
    const MUL1: u64 = 0x000f_4240_0000_0064;
    const MUL2: u64 = 0x0000_2710_0000_0001;
    let mut x = v.wrapping_sub(0x3030_3030_3030_3030);
    x = x.wrapping_mul(10).wrapping_add(x >> 8);
    ((x & MASK).wrapping_mul(MUL1)).wrapping_add(((x >> 16) & MASK).wrapping_mul(MUL2)) >> 32
}

#[inline(always)]
fn load8(s: &[u8], at: usize) -> u64 {
    let mut w = [0u8; 8];
    w.copy_from_slice(&s[at..at + 8]);
    u64::from_le_bytes(w)
}

/// High bit set in every byte of `v` that is not an ASCII digit (exact
/// for the first non-digit byte, which is all the callers use: carries and
/// borrows only start at a non-digit and move towards later bytes).
#[inline(always)]
fn non_digit_mask(v: u64) -> u64 {
    (v.wrapping_add(0x4646_4646_4646_4646) | v.wrapping_sub(0x3030_3030_3030_3030))
        & 0x8080_8080_8080_8080
}

/// Move the `k` (1..=8) leading digit bytes of `v` to the top of the word
/// and pad the bottom with `'0'`, ready for [`eight_digits`].
#[inline(always)]
fn align_digits(v: u64, k: usize) -> u64 {
    if k == 8 {
        v
    } else {
        (v << (8 * (8 - k))) | (0x3030_3030_3030_3030u64 >> (8 * k))
    }
}

/// Accumulate the run of decimal digits starting at `i` into `mant`
/// (wrapping; the caller rejects runs longer than 19 digits) and return the
/// position after it.
///
/// SWAR: load eight bytes, find the first non-digit with
/// [`non_digit_mask`], shift the `k` leading digits to the top of the word,
/// pad with `'0'` and convert all eight at once.
#[inline(always)]
fn digit_run(s: &[u8], mut i: usize, mant: &mut u64) -> usize {
    let n = s.len();
    while i + 8 <= n {
        let v = load8(s, i);
        let non_digit = non_digit_mask(v);
        let k = if non_digit == 0 {
            8
        } else {
            (non_digit.trailing_zeros() / 8) as usize
        };
        if k == 0 {
            return i;
        }
        *mant = mant
            .wrapping_mul(POW10_U64[k])
            .wrapping_add(eight_digits(align_digits(v, k)));
        i += k;
        if k < 8 {
            return i;
        }
    }
    while i < n && s[i].is_ascii_digit() {
        *mant = mant.wrapping_mul(10).wrapping_add(u64::from(s[i] - b'0'));
        i += 1;
    }
    i
}

/// The common short number, `[-+]ddd.ddd` with at most 8 digits in all,
/// from two 8-byte loads: locate the point, squeeze it out, convert the
/// (at most) eight digits at once. `None` for anything else (the general
/// path takes over). Needs 17 readable bytes.
#[inline(always)]
pub(crate) fn parse_short(s: &[u8]) -> Option<(f64, f64, usize)> {
    // Branch-free: the sign of a noisy channel's values is random.
    let c0 = s[0];
    let neg = c0 == b'-';
    let start = usize::from(neg | (c0 == b'+'));
    let lo = load8(s, start);
    let nd = non_digit_mask(lo);
    if nd == 0 {
        return None;
    }
    let p = (nd.trailing_zeros() / 8) as usize;
    let c = s[start + p];
    let (m, frac, end) = if c == b'.' {
        let low = if p == 0 { 0 } else { u64::MAX >> (64 - 8 * p) };
        let hi = load8(s, start + 8);
        let merged = (lo & low) | ((lo >> 8) & !low) | (hi << 56);
        let nd2 = non_digit_mask(merged);
        let k = if nd2 == 0 {
            8
        } else {
            (nd2.trailing_zeros() / 8) as usize
        };
        let end = start + k + 1;
        if k == 0 || (k == 8 && s[end].is_ascii_digit()) {
            return None;
        }
        (eight_digits(align_digits(merged, k)), k - p, end)
    } else {
        if p == 0 {
            return None;
        }
        (eight_digits(align_digits(lo, p)), 0, start + p)
    };
    if matches!(s[end], b'e' | b'E') {
        return None;
    }
    // `m < 10⁸`: exact, and the sign set by its bit (as `-v` does for a
    // non-negative `v`, −0 included) without a branch.
    let v = exact_small_f64(m);
    let v = f64::from_bits(v.to_bits() | (u64::from(neg) << 63));
    Some((v, POW10[frac], end))
}

/// `m as f64` for `m < 2⁵²`, bit for bit, without `cvtsi2sd`: that
/// instruction merges into its destination register, a false dependency
/// that chained every number of a row to the previous one. `2⁵² + m` is
/// an `f64` with `m` as its low mantissa bits; subtracting `2⁵²` is exact.
#[inline(always)]
fn exact_small_f64(m: u64) -> f64 {
    debug_assert!(m < 1 << 52);
    const TWO_52: u64 = 0x4330_0000_0000_0000;
    f64::from_bits(TWO_52 | m) - f64::from_bits(TWO_52)
}

/// Any length: plain decimals and exponents on the Clinger fast path,
/// the rest to [`parse_slow`].
#[inline(always)]
pub(crate) fn parse_general(s: &[u8]) -> Option<(f64, f64, usize)> {
    let n = s.len();
    let mut i = 0usize;
    let neg = match s.first() {
        Some(b'-') => {
            i = 1;
            true
        }
        Some(b'+') => {
            i = 1;
            false
        }
        _ => false,
    };
    let mut mant: u64 = 0;
    let digits_start = i;
    i = digit_run(s, i, &mut mant);
    let int_digits = i - digits_start;
    let mut frac_digits = 0usize;
    if i < n && s[i] == b'.' {
        i += 1;
        let fs = i;
        i = digit_run(s, i, &mut mant);
        frac_digits = i - fs;
    }
    let total = int_digits + frac_digits;
    if total == 0 || total > 19 || mant > (1u64 << 53) {
        return parse_slow(s);
    }
    let mut e10 = -(frac_digits as i64);
    if i < n && (s[i] == b'e' || s[i] == b'E') {
        let mut j = i + 1;
        let eneg = match s.get(j) {
            Some(b'-') => {
                j += 1;
                true
            }
            Some(b'+') => {
                j += 1;
                false
            }
            _ => false,
        };
        let es = j;
        let mut ev: i64 = 0;
        while j < n && s[j].is_ascii_digit() {
            ev = (ev * 10 + i64::from(s[j] - b'0')).min(1 << 20);
            j += 1;
        }
        if j > es {
            e10 += if eneg { -ev } else { ev };
            i = j;
        }
        // Without exponent digits the `e` is not part of the number.
    }
    let m = mant as f64;
    let m = if neg { -m } else { m };
    match e10 {
        0 => Some((m, 1.0, i)),
        1..=22 => Some((m * POW10[e10 as usize], 1.0, i)),
        -22..=-1 => Some((m, POW10[(-e10) as usize], i)),
        _ => parse_slow(s),
    }
}

/// Length of the longest prefix of `s` matching the grammar, 0 if none.
fn token_len(s: &[u8]) -> usize {
    let n = s.len();
    let mut i = usize::from(matches!(s.first(), Some(b'+' | b'-')));
    let word =
        |i: usize, w: &[u8]| s.len() >= i + w.len() && s[i..i + w.len()].eq_ignore_ascii_case(w);
    if word(i, b"infinity") {
        return i + 8;
    }
    if word(i, b"inf") || word(i, b"nan") {
        return i + 3;
    }
    let int_start = i;
    while i < n && s[i].is_ascii_digit() {
        i += 1;
    }
    let mut digits = i - int_start;
    if i < n && s[i] == b'.' {
        let fs = i + 1;
        let mut j = fs;
        while j < n && s[j].is_ascii_digit() {
            j += 1;
        }
        digits += j - fs;
        if digits > 0 {
            i = j;
        }
    }
    if digits == 0 {
        return 0;
    }
    if i < n && (s[i] == b'e' || s[i] == b'E') {
        let mut j = i + 1;
        if matches!(s.get(j), Some(b'+' | b'-')) {
            j += 1;
        }
        let es = j;
        while j < n && s[j].is_ascii_digit() {
            j += 1;
        }
        if j > es {
            i = j;
        }
    }
    i
}

/// Everything outside the fast paths, kept out of line so they stay small:
/// delimit the number by the grammar, then `str::parse::<f64>`.
#[cold]
#[inline(never)]
fn parse_slow(s: &[u8]) -> Option<(f64, f64, usize)> {
    let len = token_len(s);
    if len == 0 {
        return None;
    }
    // The token is ASCII by construction.
    let text = std::str::from_utf8(&s[..len]).ok()?;
    text.parse::<f64>().ok().map(|v| (v, 1.0, len))
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// The property: `parse_f64` agrees with `str::parse::<f64>` (same
    /// acceptance, the same bits, NaN included), and the prefix parser stops at
    /// the end of a valid number followed by a delimiter, with the same bits
    /// on every path (the short SWAR path needs 17 readable bytes).
    fn agrees(bytes: &[u8]) -> std::result::Result<(), TestCaseError> {
        let want = std::str::from_utf8(bytes)
            .ok()
            .and_then(|t| t.parse::<f64>().ok());
        let got = parse_f64(bytes);
        match (want, got) {
            (None, None) => {}
            (Some(w), Some(g)) => {
                prop_assert!(
                    w.to_bits() == g.to_bits(),
                    "{:?}: std {w:e}, ours {g:e}",
                    String::from_utf8_lossy(bytes)
                );
                for tail in [
                    &b",0.5,1.25,2.5,3.75\n"[..],
                    b"\n12345678901234567890",
                    b" ",
                ] {
                    let mut padded = bytes.to_vec();
                    padded.extend_from_slice(tail);
                    let (v, len) = parse_number(&padded).expect("valid prefix");
                    prop_assert_eq!(len, bytes.len());
                    prop_assert_eq!(w.to_bits(), v.to_bits());
                }
            }
            (w, g) => prop_assert!(
                false,
                "{:?}: std {w:?}, ours {g:?}",
                String::from_utf8_lossy(bytes)
            ),
        }
        Ok(())
    }

    fn number_strings() -> impl Strategy<Value = Vec<u8>> {
        prop_oneof![
            // Decimals: signs, leading zeros, short and long mantissas,
            // optional point and exponent (possibly without digits).
            4 => "[+-]?0{0,3}[0-9]{0,12}(\\.[0-9]{0,12})?([eE][+-]?[0-9]{0,3})?",
            2 => "[+-]?[0-9]{0,30}(\\.[0-9]{0,30})?([eE][+-]?[0-9]{1,5})?",
            // Values printed by Rust itself, shortest and long forms.
            2 => any::<f64>().prop_map(|v| format!("{v}")),
            1 => any::<f64>().prop_map(|v| format!("{v:e}")),
            1 => (any::<f64>(), 0usize..25).prop_map(|(v, d)| format!("{v:.d$}")),
            1 => ((0u64..(1 << 53)), -30i32..30).prop_map(|(m, e)| format!("{m}e{e}")),
            // Words, valid and not.
            1 => "[+-]?(inf|INF|Inf|iNf|infinity|Infinity|INFINITY|nan|NaN|NAN|infin|infinityy|nana|in|na)",
            // Near misses and noise.
            2 => "[0-9eE.+\\-inaf ,]{0,20}",
        ]
        .prop_map(String::into_bytes)
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(100_000))]

        #[test]
        fn agrees_with_std_parse(bytes in number_strings()) {
            agrees(&bytes)?;
        }

        #[test]
        fn random_bytes_agree_with_std_parse(bytes in proptest::collection::vec(any::<u8>(), 0..24)) {
            agrees(&bytes)?;
        }
    }

    proptest! {
        #[test]
        fn short_path_is_correctly_rounded(m in 0u64..100_000_000, frac in 0usize..9, neg: bool, lead in 0usize..3) {
            // Short numbers (≤ 8 digits), optionally with leading zeros.
            let digits = format!("{}{m}", "0".repeat(lead));
            let text = if frac == 0 || frac >= digits.len() {
                digits.clone()
            } else {
                format!("{}.{}", &digits[..digits.len() - frac], &digits[digits.len() - frac..])
            };
            let text = if neg { format!("-{text}") } else { text };
            agrees(text.as_bytes())?;
        }

        #[test]
        fn fast_path_is_correctly_rounded(m in 0u64..(1u64 << 53), frac in 0usize..19, neg: bool, e in -25i32..25) {
            let digits = m.to_string();
            let text = if frac == 0 || frac >= digits.len() {
                digits.clone()
            } else {
                format!("{}.{}", &digits[..digits.len() - frac], &digits[digits.len() - frac..])
            };
            let text = if neg { format!("-{text}") } else { text };
            agrees(text.as_bytes())?;
            agrees(format!("{text}e{e}").as_bytes())?;
        }
    }

    #[test]
    fn number_forms() {
        for t in [
            "1e3",
            "-2.5E-3",
            "0.1",
            ".5",
            "5.",
            "5.e3",
            "12345678901234567890.5",
            "inf",
            "-nan",
            "+Infinity",
            "0.0183216",
            "15289.885",
            "-9.812345",
            "12345678",
            "1234.5678",
            "123456789.5",
            "+7",
            "-.25",
            "1.5e2",
            "1e22",
            "1e23",
            "9007199254740993",
            "1e-400",
            "1e400",
            "-0",
            "0e999999999999",
        ] {
            agrees(t.as_bytes()).unwrap();
            assert!(parse_f64(t.as_bytes()).is_some(), "{t}");
        }
        for bad in [
            "abc", "-", "+", ".", "-.", "e5", "1e", "1e+", "1.2.3", " 1", "1 ", "infin", "nan1",
            "0x10", "1_000", "",
        ] {
            assert!(parse_f64(bad.as_bytes()).is_none(), "{bad}");
            assert!(bad.parse::<f64>().is_err(), "{bad}");
        }
        assert_eq!(parse_number(b"1e,2"), Some((1.0, 1)));
        assert_eq!(parse_number(b"info"), Some((f64::INFINITY, 3)));
        assert!(parse_number(b"-,0.5,1.25,2.5,3.75\n").is_none());
        assert!(parse_number(b".,0.5,1.25,2.5,3.75\n").is_none());
        assert_eq!(parse_finite(b"inf"), None);
        assert_eq!(parse_finite(b"2.5"), Some(2.5));
    }
}

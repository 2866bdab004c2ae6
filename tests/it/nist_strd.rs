//! Certification of `strapcal::solver` against the NIST/ITL Statistical
//! Reference Datasets for nonlinear regression (StRD).
//!
//! Source of every expected value: the NIST StRD file of the problem, as
//! copied unchanged into `tests/data/nist_strd/NAME.dat` (see the README
//! there): the two certified starting points ("Start 1", "Start 2"), the
//! certified parameter values (11 significant digits) and the certified
//! residual sum of squares are read from that file by [`parse`]; nothing is
//! typed in by hand. The models and their analytic Jacobians are written
//! out below from the "Model:" line of each file.
//!
//! Criterion (the usual one for StRD, McCullough 1999, "Assessing the
//! reliability of statistical software", Am. Statistician 53(2)): the log
//! relative error LRE = −log₁₀(|x − c|/|c|) of every parameter and of the
//! residual sum of squares is ≥ 6, from both starts, with the solver's
//! default options except the iteration limit (see [`options`]).
//!
//! Starts that the solver does not certify are listed in [`EXPECTED_FAILURES`]
//! with the measured reason; for those the test asserts that the failure is
//! loud (an error, or a result detectably off the certified values) — and
//! that they still fail, so the list stays honest.

use argmin::core::{Error as ArgminError, Jacobian, Operator};
use nalgebra::{DMatrix, DVector};
use std::f64::consts::PI;
use std::path::PathBuf;
use std::time::Instant;
use strapcal::solver::{central_difference_jacobian, minimize, LmError, LmOptions, LmOutcome};

/// How a start falls short of the certified values.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Shortfall {
    /// `minimize` returns an error.
    Error,
    /// `minimize` reports convergence, but at a point other than the
    /// certified minimum: detected only by the certified values.
    WrongPoint,
    /// Every parameter agrees to ≥ 6 digits, the residual sum of squares
    /// does not.
    RssOnly,
}

/// Starts that do not reach 6 certified digits: (problem, start, how, the
/// measured reason). Each must still fail, in exactly this way.
const EXPECTED_FAILURES: &[(&str, usize, Shortfall, &str)] = &[
    (
        "BoxBOD",
        1,
        Shortfall::WrongPoint,
        "from (1, 1), after four rejected trials, the first accepted step takes b2 from 1 \
         to 114.8 (b1 to 88): there exp(−b2·x) ≈ e⁻¹¹⁵ at every x ≥ 1, the b2 column of J \
         vanishes, the model is the constant b1 and the iterates settle on b1 = mean(y) = \
         172.5 — a stationary plateau at b2 → ∞. Stops after 12 iterations by the step \
         test with χ² = 9771.5 against the certified 1168.0",
    ),
    (
        "MGH10",
        1,
        Shortfall::Error,
        "from (2, 400000, 25000) b1 collapses to ≈ 1e-51 with b2 ≈ 4e5 and the iterates \
         crawl along the curved valley: b3 = 25000 → 3443 after 1000 iterations (χ² = \
         1.50e6; certified 87.9 at b3 = 345); 10000 iterations only reach b3 = 2639, \
         χ² = 1.38e6. Iteration limit",
    ),
    (
        "Lanczos1",
        1,
        Shortfall::RssOnly,
        "all six parameters agree to ≥ 9.1 digits; the RSS (certified 1.4308e-25, \
         residuals ≈ 9e-14) comes out 1.598e-25. In exact arithmetic the RSS at our b is \
         1.5967e-25: the gradient test (absolute 1e-13 when χ² ≈ 0) stops with b about \
         1.5 certified σ off (σ/b ≈ 1e-10 … 6e-10), and double-precision evaluation adds \
         7e-4 relative: 6 digits of this RSS are out of reach in f64",
    ),
    (
        "Lanczos1",
        2,
        Shortfall::RssOnly,
        "as start 1: all parameters agree to ≥ 8.7 digits, RSS 2.244e-25 against the \
         certified 1.4308e-25 (stopped by the gradient test; the RSS is below f64 \
         resolution at the 6-digit level)",
    ),
];

/// The solver's defaults except the iteration limit, raised from 200 to
/// 1000 for the slowly converging problems (MGH17 start 1 needs ≈ 580
/// iterations, Bennett5 ≈ 300).
fn options() -> LmOptions {
    LmOptions {
        max_iters: 1000,
        ..LmOptions::default()
    }
}

/// One certified problem, parsed from its NIST file.
#[derive(Debug, Clone)]
struct NistProblem {
    name: String,
    difficulty: String,
    starts: [Vec<f64>; 2],
    certified: Vec<f64>,
    certified_rss: f64,
    /// Responses.
    y: Vec<f64>,
    /// Predictors, one row per observation.
    x: Vec<Vec<f64>>,
}

fn data_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/nist_strd")
}

/// `(first, last)` of a "Name (lines a to b)" entry of NIST's header.
fn line_range(text: &str, what: &str) -> (usize, usize) {
    let line = text
        .lines()
        .find(|l| l.to_lowercase().contains(&what.to_lowercase()) && l.contains("(lines"))
        .unwrap_or_else(|| panic!("no '{what} (lines a to b)' in the header"));
    let inner = line
        .split("(lines")
        .nth(1)
        .unwrap()
        .trim_end_matches([')', ' ']);
    let nums: Vec<usize> = inner
        .split_whitespace()
        .filter_map(|t| t.trim_end_matches(')').parse().ok())
        .collect();
    assert_eq!(nums.len(), 2, "bad range in {line:?}");
    (nums[0], nums[1])
}

/// Parse NIST's StRD `.dat` format: the header gives the line ranges of
/// the starting values (`bK = start1 start2 certified sd`), the certified
/// values (then "Residual Sum of Squares:") and the data (`y x…`).
fn parse(name: &str) -> NistProblem {
    let path = data_dir().join(format!("{name}.dat"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let lines: Vec<&str> = text.lines().collect();
    let get = |n: usize| lines[n - 1]; // NIST numbers lines from 1
    let (s0, s1) = line_range(&text, "Starting Values");
    let (_, c1) = line_range(&text, "Certified Values");
    let (d0, d1) = line_range(&text, "Data");
    let mut starts = [Vec::new(), Vec::new()];
    let mut certified = Vec::new();
    for n in s0..=s1 {
        let (lhs, rhs) = get(n).split_once('=').expect("parameter line 'bK = …'");
        assert_eq!(lhs.trim(), format!("b{}", n - s0 + 1), "line {n}");
        let v: Vec<f64> = rhs.split_whitespace().map(|t| t.parse().unwrap()).collect();
        assert_eq!(v.len(), 4, "line {n}: start1 start2 certified sd");
        starts[0].push(v[0]);
        starts[1].push(v[1]);
        certified.push(v[2]);
    }
    let certified_rss = (s1 + 1..=c1)
        .find_map(|n| get(n).split_once("Residual Sum of Squares:"))
        .map(|(_, v)| v.trim().parse::<f64>().unwrap())
        .expect("certified residual sum of squares");
    let mut y = Vec::new();
    let mut x = Vec::new();
    for n in d0..=d1 {
        let v: Vec<f64> = get(n)
            .split_whitespace()
            .map(|t| t.parse().unwrap())
            .collect();
        assert!(v.len() >= 2, "line {n}: y x…");
        y.push(v[0]);
        x.push(v[1..].to_vec());
    }
    let n_obs: usize = text
        .lines()
        .find_map(|l| l.trim().strip_prefix("Number of Observations:"))
        .map(|v| v.trim().parse().unwrap())
        .expect("number of observations");
    assert_eq!(y.len(), n_obs, "{name}: data block");
    let difficulty = ["Lower", "Average", "Higher"]
        .into_iter()
        .find(|d| text.contains(&format!("{d} Level of Difficulty")))
        .expect("level of difficulty")
        .to_string();
    NistProblem {
        name: name.into(),
        difficulty,
        starts,
        certified,
        certified_rss,
        y,
        x,
    }
}

/// A model: value and gradient with respect to b at predictors x.
type ModelFn = fn(&[f64], &[f64]) -> (f64, Vec<f64>);

/// Rational polynomial N(x)/D(x), N = Σ_{k<nn} b_k x^k, D = 1 + Σ b_{nn+k} x^{k+1}.
fn rational(b: &[f64], x: f64, nn: usize) -> (f64, Vec<f64>) {
    let nd = b.len() - nn;
    let num: f64 = (0..nn).map(|k| b[k] * x.powi(k as i32)).sum();
    let den: f64 = 1.0
        + (0..nd)
            .map(|k| b[nn + k] * x.powi(k as i32 + 1))
            .sum::<f64>();
    let mut g: Vec<f64> = (0..nn).map(|k| x.powi(k as i32) / den).collect();
    g.extend((0..nd).map(|k| -num * x.powi(k as i32 + 1) / (den * den)));
    (num / den, g)
}

/// The model of each problem, from the "Model:" line of its NIST file.
fn model_of(name: &str) -> ModelFn {
    match name {
        // y = b1*(1-exp[-b2*x])
        "Misra1a" | "BoxBOD" => |b, x| {
            let e = (-b[1] * x[0]).exp();
            (b[0] * (1.0 - e), vec![1.0 - e, b[0] * x[0] * e])
        },
        // y = b1 * (1-(1+b2*x/2)**(-2))
        "Misra1b" => |b, x| {
            let u = 1.0 + b[1] * x[0] / 2.0;
            (
                b[0] * (1.0 - u.powi(-2)),
                vec![1.0 - u.powi(-2), b[0] * x[0] * u.powi(-3)],
            )
        },
        // y = b1 * (1-(1+2*b2*x)**(-.5))
        "Misra1c" => |b, x| {
            let u = 1.0 + 2.0 * b[1] * x[0];
            (
                b[0] * (1.0 - u.powf(-0.5)),
                vec![1.0 - u.powf(-0.5), b[0] * x[0] * u.powf(-1.5)],
            )
        },
        // y = b1*b2*x*((1+b2*x)**(-1))
        "Misra1d" => |b, x| {
            let u = 1.0 + b[1] * x[0];
            (
                b[0] * b[1] * x[0] / u,
                vec![b[1] * x[0] / u, b[0] * x[0] / (u * u)],
            )
        },
        // y = exp[-b1*x]/(b2+b3*x)
        "Chwirut1" | "Chwirut2" => |b, x| {
            let e = (-b[0] * x[0]).exp();
            let d = b[1] + b[2] * x[0];
            (
                e / d,
                vec![-x[0] * e / d, -e / (d * d), -x[0] * e / (d * d)],
            )
        },
        // y = b1*x**b2
        "DanWood" => |b, x| {
            let p = x[0].powf(b[1]);
            (b[0] * p, vec![p, b[0] * p * x[0].ln()])
        },
        // y = (b1 + b2*x + b3*x**2 + b4*x**3) / (1 + b5*x + b6*x**2 + b7*x**3)
        "Thurber" | "Hahn1" => |b, x| rational(b, x[0], 4),
        // y = (b1 + b2*x + b3*x**2) / (1 + b4*x + b5*x**2)
        "Kirby2" => |b, x| rational(b, x[0], 3),
        // y = (b1/b2) * exp[-0.5*((x-b3)/b2)**2]
        "Eckerle4" => |b, x| {
            let u = (x[0] - b[2]) / b[1];
            let e = (-0.5 * u * u).exp();
            (
                b[0] / b[1] * e,
                vec![
                    e / b[1],
                    b[0] * e * (u * u - 1.0) / (b[1] * b[1]),
                    b[0] * e * u / (b[1] * b[1]),
                ],
            )
        },
        // y = b1 / (1+exp[b2-b3*x])
        "Rat42" => |b, x| {
            let e = (b[1] - b[2] * x[0]).exp();
            let d = 1.0 + e;
            (
                b[0] / d,
                vec![1.0 / d, -b[0] * e / (d * d), b[0] * x[0] * e / (d * d)],
            )
        },
        // y = b1 / ((1+exp[b2-b3*x])**(1/b4))
        "Rat43" => |b, x| {
            let e = (b[1] - b[2] * x[0]).exp();
            let d = 1.0 + e;
            let p = d.powf(-1.0 / b[3]);
            let q = b[0] * p / (b[3] * d); // b1 d^(-1/b4 - 1) / b4
            (
                b[0] * p,
                vec![p, -q * e, q * x[0] * e, b[0] * p * d.ln() / (b[3] * b[3])],
            )
        },
        // y = b1*(x**2+x*b2) / (x**2+x*b3+b4)
        "MGH09" => |b, x| {
            let x = x[0];
            let n = x * x + x * b[1];
            let d = x * x + x * b[2] + b[3];
            (
                b[0] * n / d,
                vec![
                    n / d,
                    b[0] * x / d,
                    -b[0] * n * x / (d * d),
                    -b[0] * n / (d * d),
                ],
            )
        },
        // y = b1 * exp[b2/(x+b3)]
        "MGH10" => |b, x| {
            let s = x[0] + b[2];
            let e = (b[1] / s).exp();
            (b[0] * e, vec![e, b[0] * e / s, -b[0] * e * b[1] / (s * s)])
        },
        // y = b1 + b2*exp[-x*b4] + b3*exp[-x*b5]
        "MGH17" => |b, x| {
            let (e4, e5) = ((-x[0] * b[3]).exp(), (-x[0] * b[4]).exp());
            (
                b[0] + b[1] * e4 + b[2] * e5,
                vec![1.0, e4, e5, -b[1] * x[0] * e4, -b[2] * x[0] * e5],
            )
        },
        // y = b1 * (b2+x)**(-1/b3)
        "Bennett5" => |b, x| {
            let u = b[1] + x[0];
            let p = u.powf(-1.0 / b[2]);
            (
                b[0] * p,
                vec![p, -b[0] * p / (b[2] * u), b[0] * p * u.ln() / (b[2] * b[2])],
            )
        },
        // y = b1*exp(-b2*x) + b3*exp(-b4*x) + b5*exp(-b6*x)
        "Lanczos1" | "Lanczos2" | "Lanczos3" => |b, x| {
            let e: Vec<f64> = (0..3).map(|k| (-b[2 * k + 1] * x[0]).exp()).collect();
            let mut g = Vec::with_capacity(6);
            for k in 0..3 {
                g.push(e[k]);
                g.push(-b[2 * k] * x[0] * e[k]);
            }
            ((0..3).map(|k| b[2 * k] * e[k]).sum(), g)
        },
        // y = b1*exp( -b2*x ) + b3*exp( -(x-b4)**2 / b5**2 ) + b6*exp( -(x-b7)**2 / b8**2 )
        "Gauss1" | "Gauss2" | "Gauss3" => |b, x| {
            let x = x[0];
            let e = (-b[1] * x).exp();
            let mut f = b[0] * e;
            let mut g = vec![e, -b[0] * x * e];
            for k in [2, 5] {
                let (a, c, w) = (b[k], b[k + 1], b[k + 2]);
                let u = x - c;
                let gk = (-(u * u) / (w * w)).exp();
                f += a * gk;
                g.push(gk);
                g.push(a * gk * 2.0 * u / (w * w));
                g.push(a * gk * 2.0 * u * u / (w * w * w));
            }
            (f, g)
        },
        // y = b1 + b2*cos( 2*pi*x/12 ) + b3*sin( 2*pi*x/12 )
        //        + b5*cos( 2*pi*x/b4 ) + b6*sin( 2*pi*x/b4 )
        //        + b8*cos( 2*pi*x/b7 ) + b9*sin( 2*pi*x/b7 )
        "ENSO" => |b, x| {
            let x = x[0];
            let a = 2.0 * PI * x / 12.0;
            let mut f = b[0] + b[1] * a.cos() + b[2] * a.sin();
            let mut g = vec![1.0, a.cos(), a.sin(), 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
            for k in [3, 6] {
                let p = b[k];
                let a = 2.0 * PI * x / p;
                let (c, s) = (a.cos(), a.sin());
                f += b[k + 1] * c + b[k + 2] * s;
                // ∂a/∂p = −a/p
                g[k] = (-b[k + 1] * s + b[k + 2] * c) * (-a / p);
                g[k + 1] = c;
                g[k + 2] = s;
            }
            (f, g)
        },
        // log[y] = b1 - b2*x1 * exp[-b3*x2]  (the response is log y)
        "Nelson" => |b, x| {
            let e = (-b[2] * x[1]).exp();
            (
                b[0] - b[1] * x[0] * e,
                vec![1.0, -x[0] * e, b[1] * x[0] * x[1] * e],
            )
        },
        // pi = 3.14159…; y = b1 - b2*x - arctan[b3/(x-b4)]/pi
        "Roszman1" => |b, x| {
            let x = x[0];
            let s = x - b[3];
            let w = b[2] / s;
            let k = 1.0 / (PI * (1.0 + w * w));
            (
                b[0] - b[1] * x - w.atan() / PI,
                vec![1.0, -x, -k / s, -k * b[2] / (s * s)],
            )
        },
        other => panic!("no model for {other}"),
    }
}

/// The response fitted: NIST fits log y for Nelson, y otherwise.
fn response(name: &str, y: f64) -> f64 {
    if name == "Nelson" {
        y.ln()
    } else {
        y
    }
}

/// A NIST problem as an argmin problem: residuals f(x; b) − y.
struct Fit {
    model: ModelFn,
    y: Vec<f64>,
    x: Vec<Vec<f64>>,
}

impl Fit {
    fn new(p: &NistProblem) -> Self {
        Fit {
            model: model_of(&p.name),
            y: p.y.iter().map(|&y| response(&p.name, y)).collect(),
            x: p.x.clone(),
        }
    }
}

impl Operator for Fit {
    type Param = DVector<f64>;
    type Output = DVector<f64>;
    fn apply(&self, b: &DVector<f64>) -> Result<DVector<f64>, ArgminError> {
        Ok(DVector::from_iterator(
            self.y.len(),
            self.x
                .iter()
                .zip(&self.y)
                .map(|(x, y)| (self.model)(b.as_slice(), x).0 - y),
        ))
    }
}

impl Jacobian for Fit {
    type Param = DVector<f64>;
    type Jacobian = DMatrix<f64>;
    fn jacobian(&self, b: &DVector<f64>) -> Result<DMatrix<f64>, ArgminError> {
        let mut j = DMatrix::zeros(self.y.len(), b.len());
        for (i, x) in self.x.iter().enumerate() {
            let (_, g) = (self.model)(b.as_slice(), x);
            for (k, v) in g.into_iter().enumerate() {
                j[(i, k)] = v;
            }
        }
        Ok(j)
    }
}

/// Every problem of the StRD nonlinear regression suite.
const PROBLEMS: &[&str] = &[
    "Misra1a", "Chwirut2", "Chwirut1", "Lanczos3", "Gauss1", "Gauss2", "DanWood", "Misra1b",
    "Kirby2", "Hahn1", "Nelson", "MGH17", "Lanczos1", "Lanczos2", "Gauss3", "Misra1c", "Misra1d",
    "Roszman1", "ENSO", "MGH09", "Thurber", "BoxBOD", "Rat42", "MGH10", "Eckerle4", "Rat43",
    "Bennett5",
];

/// Log relative error, capped at 11 (the certified digits).
fn lre(value: f64, certified: f64) -> f64 {
    let rel = ((value - certified) / certified).abs();
    if rel.is_nan() {
        0.0
    } else if rel == 0.0 {
        11.0
    } else {
        (-rel.log10()).clamp(0.0, 11.0)
    }
}

/// The outcome of one start.
struct Run {
    result: Result<LmOutcome, LmError>,
    /// Minimum LRE over the parameters (0 on error).
    param_lre: f64,
    /// LRE of the residual sum of squares (0 on error).
    rss_lre: f64,
    seconds: f64,
}

impl Run {
    fn min_lre(&self) -> f64 {
        self.param_lre.min(self.rss_lre)
    }

    /// How it falls short of 6 digits, if it does.
    fn shortfall(&self) -> Option<Shortfall> {
        match (&self.result, self.param_lre >= 6.0, self.rss_lre >= 6.0) {
            (Err(_), _, _) => Some(Shortfall::Error),
            (Ok(_), true, true) => None,
            (Ok(_), true, false) => Some(Shortfall::RssOnly),
            (Ok(_), false, _) => Some(Shortfall::WrongPoint),
        }
    }
}

fn run(p: &NistProblem, start: usize) -> Run {
    let t = Instant::now();
    let result = minimize(
        Fit::new(p),
        DVector::from_vec(p.starts[start].clone()),
        &options(),
    );
    let seconds = t.elapsed().as_secs_f64();
    let (param_lre, rss_lre) = match &result {
        Ok(o) => (
            o.x.iter()
                .zip(&p.certified)
                .map(|(&v, &c)| lre(v, c))
                .fold(11.0, f64::min),
            lre(o.chi2, p.certified_rss),
        ),
        Err(_) => (0.0, 0.0),
    };
    Run {
        result,
        param_lre,
        rss_lre,
        seconds,
    }
}

fn expected_failure(name: &str, start: usize) -> Option<Shortfall> {
    EXPECTED_FAILURES
        .iter()
        .find(|(n, s, _, _)| *n == name && *s == start + 1)
        .map(|&(_, _, how, _)| how)
}

#[test]
fn certified_values_from_both_starts() {
    let t0 = Instant::now();
    let mut problems = Vec::new();
    println!(
        "{:<9} {:<8} | {:>5} {:>5} {:>6} | {:>5} {:>5} {:>6} | start 1 / start 2",
        "problem", "level", "LRE b", "RSS", "iters", "LRE b", "RSS", "iters"
    );
    for name in PROBLEMS {
        let p = parse(name);
        let runs = [run(&p, 0), run(&p, 1)];
        let desc = |r: &Run| match &r.result {
            Ok(o) => format!("{} ({:.1} ms)", o.termination, 1e3 * r.seconds),
            Err(e) => format!("ERROR {e} ({:.1} ms)", 1e3 * r.seconds),
        };
        let its = |r: &Run| match &r.result {
            Ok(o) => o.iterations.to_string(),
            Err(LmError::IterationLimit { iterations, .. })
            | Err(LmError::NoProgress { iterations, .. }) => format!("{iterations}!"),
            Err(_) => "-".into(),
        };
        println!(
            "{:<9} {:<8} | {:>5.1} {:>5.1} {:>6} | {:>5.1} {:>5.1} {:>6} | {} / {}",
            p.name,
            p.difficulty,
            runs[0].param_lre,
            runs[0].rss_lre,
            its(&runs[0]),
            runs[1].param_lre,
            runs[1].rss_lre,
            its(&runs[1]),
            desc(&runs[0]),
            desc(&runs[1])
        );
        problems.push((p, runs));
    }
    let mut wrong = Vec::new();
    for (p, runs) in &problems {
        for (s, r) in runs.iter().enumerate() {
            let where_ = match &r.result {
                Ok(o) => format!(
                    "{}, χ² = {:e}, b = {:?}",
                    o.termination,
                    o.chi2,
                    o.x.as_slice()
                ),
                Err(e) => format!("{e}"),
            };
            match (expected_failure(&p.name, s), r.shortfall()) {
                (None, None) => {}
                (None, Some(how)) => wrong.push(format!(
                    "{} start {}: LRE {:.2} < 6 ({how:?}): {where_}",
                    p.name,
                    s + 1,
                    r.min_lre()
                )),
                (Some(_), None) => wrong.push(format!(
                    "{} start {} is listed as an expected failure but now reaches LRE {:.2}: \
                     remove it from EXPECTED_FAILURES",
                    p.name,
                    s + 1,
                    r.min_lre()
                )),
                (Some(want), Some(how)) if want != how => wrong.push(format!(
                    "{} start {} was expected to fail as {want:?} but fails as {how:?}: {where_}",
                    p.name,
                    s + 1
                )),
                (Some(_), Some(_)) => {
                    println!("expected failure {} start {}: {where_}", p.name, s + 1)
                }
            }
        }
    }
    let total = t0.elapsed().as_secs_f64();
    println!("total {total:.3} s");
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
    assert!(total < 10.0, "the certification took {total:.1} s");
}

/// The analytic Jacobians written above agree with central differences at
/// both certified starts and at the certified solution.
#[test]
fn analytic_jacobians_match_finite_differences() {
    for name in PROBLEMS {
        let p = parse(name);
        let fit = Fit::new(&p);
        for (label, b) in [
            ("start 1", &p.starts[0]),
            ("start 2", &p.starts[1]),
            ("certified", &p.certified),
        ] {
            let b = DVector::from_vec(b.clone());
            let j = fit.jacobian(&b).unwrap();
            let fd = central_difference_jacobian(&fit, &b).unwrap();
            // Rounding in the residuals r = f − y limits central differences
            // to ≈ ε·max(|f| + |y|)/h; allow 100 times that besides 1e-6
            // relative (the truncation error is O(h²) ≈ 4e-11).
            let size = fit
                .x
                .iter()
                .zip(&fit.y)
                .map(|(x, y)| (fit.model)(b.as_slice(), x).0.abs() + y.abs())
                .fold(0.0, f64::max);
            for k in 0..b.len() {
                let h = f64::EPSILON.cbrt() * if b[k] == 0.0 { 1.0 } else { b[k].abs() };
                let allowance = 1e-6 * j.column(k).amax() + 100.0 * f64::EPSILON * size / h;
                let err = (j.column(k) - fd.column(k)).amax();
                assert!(
                    err <= allowance,
                    "{name} {label}: column b{} differs from central differences by {err:e} \
                     (allowed {allowance:e})",
                    k + 1
                );
            }
        }
    }
}

/// The parser reads what NIST certifies (spot check against Misra1a.dat,
/// lines 41–47 and 61–74).
#[test]
fn parser_reads_the_nist_format() {
    let p = parse("Misra1a");
    assert_eq!(p.starts, [vec![500.0, 1e-4], vec![250.0, 5e-4]]);
    assert_eq!(p.certified, vec![2.3894212918E+02, 5.5015643181E-04]);
    assert_eq!(p.certified_rss, 1.2455138894E-01);
    assert_eq!(p.y.len(), 14);
    assert_eq!((p.y[0], p.x[0][0]), (10.07, 77.6));
    assert_eq!(p.difficulty, "Lower");
    let n = parse("Nelson");
    assert_eq!(n.x[0].len(), 2);
    assert_eq!(n.y.len(), 128);
}

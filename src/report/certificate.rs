//! The calibration certificate (`strapcal report --certificate`): the
//! report's results restated as an ISO/IEC 17025:2017 calibration
//! certificate with every item of §7.8.2.1 (common to all reports) and
//! §7.8.4.1 (specific to calibration certificates) that the inputs can
//! supply, and a list, on the first page, of those they cannot.
//!
//! Where each item comes from:
//! - the laboratory, the place of calibration, the customer, the
//!   authoriser, the reference equipment (per station, with its
//!   certificate and due date), the decision rule and the date of issue
//!   from the laboratory file ([`Lab`], `lab.toml`, format in
//!   `docs/report.md`);
//! - the item (description, model, serial, lot), the date of the
//!   measurements, the temperature and the station from the manifests
//!   (`serial`, `model`, `lot`, `[conditions]`,
//!   [`crate::dataset::conditions`]);
//! - the method, the results and their uncertainty, the results before and
//!   after adjustment (the heading sweep) and the specification from the
//!   report ([`crate::report::Report`]).
//!
//! Results are printed in the report's display units (gyro biases °/h or
//! °/s, accelerometer biases mg, scale and cross-axis terms ppm or %,
//! angles arcsec), each with its expanded uncertainty U = k·u, k = 2
//! (JCGM 100:2008, GUM §6.2–6.3: coverage probability ≈ 95 % for a normal
//! distribution), u the fit's 1σ ([`crate::calibrate::file`]). The
//! conformity statement follows the decision rule of the laboratory file:
//! simple acceptance (guard band w = 0) or guarded acceptance with w = U
//! (ILAC-G8:09/2019, "Guidelines on Decision Rules and Statements of
//! Conformity", binary statements), so that a PASS has a probability of
//! false acceptance below 2.5 % under a normal distribution.
//!
//! The certificate number is `PREFIX-NNNNNN`, the record number, when the
//! run is recorded (`--record`), else `PREFIX-` and 12 hex digits of a
//! fingerprint of the datasets' and the calibration file's fingerprints:
//! the same inputs always give the same number. Nothing here reads the
//! clock: the date of issue is given or listed as missing.

use super::html::escape;
use super::layout::display_of;
use super::Report;
use crate::calibrate::file::CalibrationFile;
use crate::dataset::conditions::{Timestamp, UnitIdentity};
use crate::error::{Error, Location, Result};
use crate::geo::units::{RAD_PER_ARCSEC, RAD_S_PER_DEG_H, STANDARD_GRAVITY_M_S2};
use crate::io::fingerprint::Fingerprint;
use crate::io::number_format::{fixed, signed, unsigned, unsigned_opt};
use serde::{Deserialize, Serialize};
use std::fmt::Write;
use std::path::Path;

/// Version of the `strapcal-certificate` JSON document.
pub const FORMAT_VERSION: u32 = 1;

/// The coverage factor of every expanded uncertainty on the certificate.
pub const COVERAGE_FACTOR: f64 = 2.0;

/// Certificate-number prefix when the laboratory file gives none.
pub const DEFAULT_PREFIX: &str = "CAL";

/// The decision rule of a conformity statement (ISO/IEC 17025:2017
/// §7.8.6.1; ILAC-G8:09/2019).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DecisionRule {
    /// Simple acceptance (shared risk, w = 0): conforms when |value| ≤ limit.
    Simple,
    /// Guarded acceptance with w = U: conforms when |value| ≤ limit − U.
    Guarded,
}

impl DecisionRule {
    /// The rule in words, as the certificate states it.
    pub fn text(self) -> &'static str {
        match self {
            DecisionRule::Simple => "simple acceptance (ILAC-G8:09/2019, guard band w = 0): a result conforms when its magnitude does not exceed the limit; the probability of a false acceptance may reach 50 % for a result at the limit",
            DecisionRule::Guarded => "guarded acceptance with guard band w = U (ILAC-G8:09/2019): a result conforms when its magnitude does not exceed the limit less its expanded uncertainty U (k = 2), otherwise it does not conform; the probability of a false acceptance is below 2.5 %",
        }
    }
}

/// The laboratory (`[laboratory]`).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Laboratory {
    /// Name.
    pub name: Option<String>,
    /// Postal address.
    pub address: Option<String>,
    /// Where the calibration was performed (the laboratory's premises, a
    /// site, a mobile facility).
    pub place_of_calibration: Option<String>,
    /// Accreditation (body and number), printed when given.
    pub accreditation: Option<String>,
}

/// The customer (`[customer]`).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Customer {
    /// Name.
    pub name: Option<String>,
    /// Address or other contact.
    pub contact: Option<String>,
}

/// The person authorising the certificate (`[authoriser]`).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Authoriser {
    /// Name.
    pub name: Option<String>,
    /// Function (e.g. head of laboratory).
    pub function: Option<String>,
}

/// The item as received (`[item]`, optional).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ItemNotes {
    /// Condition of the item on receipt.
    pub condition: Option<String>,
    /// Date of receipt (RFC 3339).
    pub received: Option<Timestamp>,
}

/// One piece of reference equipment (`[[reference]]`): the station a
/// manifest's `[conditions] station` names, with its calibration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Reference {
    /// The station's identification, as the manifests write it.
    pub station: String,
    /// What it is (e.g. two-axis rate table, make and model).
    pub description: Option<String>,
    /// Its calibration certificate number.
    pub certificate: Option<String>,
    /// Who issued that certificate and to which standards it is
    /// traceable.
    pub traceable_to: Option<String>,
    /// When its calibration falls due (RFC 3339).
    pub due: Option<Timestamp>,
}

/// The laboratory file (`lab.toml`).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Lab {
    /// Certificate-number prefix (default [`DEFAULT_PREFIX`]).
    pub certificate_prefix: Option<String>,
    /// Decision rule of conformity statements.
    pub decision_rule: Option<DecisionRule>,
    /// Date of issue (RFC 3339), unless `--issue-date` gives one.
    pub issue_date: Option<Timestamp>,
    /// The laboratory's method document (procedure number), printed with
    /// the method.
    pub method_document: Option<String>,
    /// `[laboratory]`.
    #[serde(default)]
    pub laboratory: Laboratory,
    /// `[customer]`.
    #[serde(default)]
    pub customer: Customer,
    /// `[authoriser]`.
    #[serde(default)]
    pub authoriser: Authoriser,
    /// `[item]`.
    #[serde(default)]
    pub item: ItemNotes,
    /// `[[reference]]`.
    #[serde(default)]
    pub reference: Vec<Reference>,
}

impl Lab {
    /// Parse a laboratory file; `origin` names it in errors.
    ///
    /// # Errors
    /// TOML syntax, an unknown key, a date that is not RFC 3339, an unknown
    /// decision rule, a prefix that is empty or holds anything but
    /// letters, digits, `-` and `/`; each at its line and column.
    pub fn from_toml_str(text: &str, origin: &Path) -> Result<Lab> {
        Lab::checked(text, origin).map_err(|e| crate::io::toml::locate(e, text, origin))
    }

    fn checked(text: &str, origin: &Path) -> Result<Lab> {
        let lab: Lab = crate::io::toml::parse(text, origin)?;
        if let Some(p) = &lab.certificate_prefix {
            let ok = !p.is_empty()
                && p.len() <= 32
                && p.chars()
                    .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '/');
            if !ok {
                return Err(Error::input(
                    Location::file(origin).with_field("certificate_prefix"),
                    format!("'{p}': expected 1 to 32 letters, digits, '-' or '/'"),
                ));
            }
        }
        for (i, r) in lab.reference.iter().enumerate() {
            if r.station.trim().is_empty() {
                return Err(Error::input(
                    Location::file(origin).with_field(format!("reference[{i}].station")),
                    "a reference needs the station it identifies",
                ));
            }
        }
        Ok(lab)
    }

    /// Read and parse a laboratory file.
    ///
    /// # Errors
    /// I/O, or as [`Lab::from_toml_str`].
    pub fn from_path(path: &Path) -> Result<Lab> {
        let text = crate::io::open::read_text(path)?;
        Lab::from_toml_str(&text, path)
    }
}

/// What the certificate is made from besides the report.
#[derive(Debug, Clone, Default)]
pub struct CertificateInputs<'a> {
    /// The laboratory file and its path.
    pub lab: Option<(&'a Path, &'a Lab)>,
    /// `--issue-date` (overrides the laboratory file's).
    pub issue_date: Option<Timestamp>,
    /// The record number of this run (`--record`).
    pub record_id: Option<i64>,
}

/// One item of §7.8 and whether the certificate carries it.
#[derive(Debug, Clone, Serialize)]
pub struct ClauseItem {
    /// The clause (`7.8.2.1 b`).
    pub clause: &'static str,
    /// What it asks for.
    pub item: &'static str,
    /// `present`, `missing` or `not-applicable`.
    pub status: &'static str,
    /// Where it comes from (or what would supply it).
    pub source: String,
}

/// The item calibrated (§7.8.2.1 g).
#[derive(Debug, Clone, Serialize)]
pub struct Item {
    /// Description (the manifest's `imu`).
    pub description: String,
    /// Model (manifest `model`).
    pub model: Option<String>,
    /// Serial number (manifest `serial`).
    pub serial: Option<String>,
    /// Lot (manifest `lot`).
    pub lot: Option<String>,
    /// Condition on receipt (`[item] condition`).
    pub condition: Option<String>,
    /// Date of receipt (`[item] received`).
    pub received: Option<String>,
}

/// The method (§7.8.2.1 f).
#[derive(Debug, Clone, Serialize)]
pub struct Method {
    /// Procedure name(s) of the datasets.
    pub procedures: Vec<String>,
    /// Fixture model (`table`, `free`).
    pub fixture: Option<String>,
    /// Calibration model (`bias-scale`, `full`).
    pub model: Option<String>,
    /// The laboratory's method document, when given.
    pub document: Option<String>,
    /// The software and its version.
    pub software: String,
}

/// One measurement (a dataset) with its date and conditions.
#[derive(Debug, Clone, Serialize)]
pub struct Measurement {
    /// `sweep` or `calibration`.
    pub role: String,
    /// Dataset fingerprint.
    pub fingerprint: String,
    /// When the data were taken (RFC 3339), when declared.
    pub date: Option<String>,
    /// Temperature, °C.
    pub temperature_c: Option<f64>,
    /// Operator.
    pub operator: Option<String>,
    /// Station (reference equipment).
    pub station: Option<String>,
}

/// One result with its expanded uncertainty.
#[derive(Debug, Clone, Serialize)]
pub struct ResultLine {
    /// Parameter name (`gyro.bias.x`).
    pub parameter: String,
    /// Unit of `value` and `expanded_uncertainty`.
    pub unit: String,
    /// Value.
    pub value: f64,
    /// Expanded uncertainty U = k·u.
    pub expanded_uncertainty: f64,
    /// k.
    pub coverage_factor: f64,
}

/// A result before and after adjustment (§7.8.4.1 d): the heading sweep.
#[derive(Debug, Clone, Serialize)]
pub struct BeforeAfter {
    /// What.
    pub quantity: String,
    /// Unit.
    pub unit: String,
    /// Before adjustment (uncalibrated outputs).
    pub before: f64,
    /// Expanded uncertainty of one point before, k = 2.
    pub before_u: Option<f64>,
    /// After adjustment (calibration applied).
    pub after: Option<f64>,
    /// Expanded uncertainty of one point after, k = 2.
    pub after_u: Option<f64>,
}

/// The traceability statement (§7.8.4.1 c).
#[derive(Debug, Clone, Serialize)]
pub struct Traceability {
    /// The reference equipment used.
    pub references: Vec<Reference>,
    /// Stations the manifests name that the laboratory file does not.
    pub unknown_stations: Vec<String>,
    /// References whose calibration was due before a measurement.
    pub overdue: Vec<String>,
}

/// One line of the conformity statement.
#[derive(Debug, Clone, Serialize)]
pub struct ConformityLine {
    /// What is limited.
    pub quantity: String,
    /// Parameter.
    pub parameter: String,
    /// Unit of the numbers.
    pub unit: String,
    /// |value|.
    pub abs_value: Option<f64>,
    /// Expanded uncertainty U (k = 2), when known.
    pub expanded_uncertainty: Option<f64>,
    /// The limit.
    pub limit: f64,
    /// Acceptance limit: limit − w.
    pub acceptance_limit: Option<f64>,
    /// `conforms`, `does not conform`, `not determined`, `no decision`.
    pub decision: String,
}

/// The conformity statement (§7.8.4.1 e, §7.8.6).
#[derive(Debug, Clone, Serialize)]
pub struct Conformity {
    /// The specification file.
    pub specification: String,
    /// Its fingerprint.
    pub specification_fingerprint: String,
    /// The rule, when the laboratory file declares one.
    pub decision_rule: Option<DecisionRule>,
    /// The rule in words.
    pub decision_rule_text: Option<String>,
    /// One line per limit.
    pub lines: Vec<ConformityLine>,
    /// `conforms`, `does not conform`, `incomplete` or `no statement`.
    pub verdict: String,
    /// The statement in words.
    pub statement: String,
}

/// The certificate document (`certificate.json`).
#[derive(Debug, Clone, Serialize)]
pub struct Certificate {
    /// `strapcal-certificate`.
    pub format: &'static str,
    /// [`FORMAT_VERSION`].
    pub format_version: u32,
    /// Title.
    pub title: String,
    /// The unique certificate number.
    pub number: String,
    /// `records-database` or `dataset-fingerprint`.
    pub number_source: &'static str,
    /// §7.8 item by item.
    pub clauses: Vec<ClauseItem>,
    /// The items the inputs did not supply (first page).
    pub missing: Vec<String>,
    /// The laboratory.
    pub laboratory: Laboratory,
    /// The customer.
    pub customer: Customer,
    /// The item.
    pub item: Item,
    /// The method.
    pub method: Method,
    /// The measurements (dates and conditions).
    pub measurements: Vec<Measurement>,
    /// Date of issue.
    pub issue_date: Option<String>,
    /// Results with U.
    pub results: Vec<ResultLine>,
    /// Parameters excluded from the results, and why (§7.8.2.1 n).
    pub exclusions: Vec<String>,
    /// How U was obtained.
    pub uncertainty_statement: String,
    /// Before and after adjustment.
    pub before_after: Vec<BeforeAfter>,
    /// Traceability.
    pub traceability: Traceability,
    /// Conformity (with a specification).
    pub conformity: Option<Conformity>,
    /// Opinions and interpretations (§7.8.4.1 f, §7.8.7).
    pub opinions: Vec<String>,
    /// The authoriser.
    pub authoriser: Authoriser,
    /// Fixed statements (the results relate only to the item calibrated).
    pub statements: Vec<String>,
    /// Warnings (a reference overdue, …).
    pub warnings: Vec<String>,
    /// The report's `created_utc`.
    pub report_created_utc: String,
    /// Paper of the print layout.
    pub paper: super::Paper,
}

/// The statement §7.8.2.1 l asks for.
pub const ONLY_THE_ITEM: &str = "The results relate only to the item calibrated.";

fn present(s: &Option<String>) -> bool {
    s.as_deref().is_some_and(|t| !t.trim().is_empty())
}

/// The calibration file of a report.
fn calibration_of(r: &Report) -> Option<&CalibrationFile> {
    r.calibration.as_ref().and_then(|c| {
        c.calibrate
            .as_ref()
            .map(|d| &d.calibration)
            .or(c.file.as_ref())
    })
}

/// The certificate number without a record: `prefix-` and 12 hex digits
/// of the fingerprint of the datasets' fingerprints (in the report's
/// order) and the calibration file's.
pub fn derived_number(r: &Report, prefix: &str) -> String {
    let mut f = Fingerprint::new();
    f.update_framed(b"strapcal-certificate");
    for d in &r.provenance.datasets {
        f.update_framed(d.fingerprint.as_bytes());
    }
    if let Some(c) = &r.provenance.calibration_file {
        f.update_framed(c.fingerprint.as_bytes());
    }
    format!("{prefix}-{:012X}", f.value() >> 16)
}

/// SI → the unit of a specification line.
fn spec_unit_factor(unit: &str) -> Option<f64> {
    match unit {
        "deg/h" => Some(1.0 / RAD_S_PER_DEG_H),
        "mg" => Some(1.0 / (STANDARD_GRAVITY_M_S2 * 1e-3)),
        "ppm" => Some(1e6),
        "arcsec" => Some(1.0 / RAD_PER_ARCSEC),
        _ => None,
    }
}

fn decide(
    rule: DecisionRule,
    abs_value: Option<f64>,
    u: Option<f64>,
    limit: f64,
) -> (Option<f64>, &'static str) {
    match (rule, abs_value, u) {
        (_, None, _) => (None, "not determined"),
        (DecisionRule::Simple, Some(v), _) => (
            Some(limit),
            if v <= limit {
                "conforms"
            } else {
                "does not conform"
            },
        ),
        (DecisionRule::Guarded, Some(v), Some(u)) => (
            Some(limit - u),
            if v <= limit - u {
                "conforms"
            } else {
                "does not conform"
            },
        ),
        (DecisionRule::Guarded, Some(_), None) => (None, "no decision: U not known"),
    }
}

fn conformity(r: &Report, rule: Option<DecisionRule>) -> Option<Conformity> {
    let spec = r.specification.as_ref()?;
    let file = r.provenance.specification_file.as_ref();
    let cal = calibration_of(r);
    let lines: Vec<ConformityLine> = spec
        .lines
        .iter()
        .map(|l| {
            let u = cal
                .and_then(|c| c.parameters.iter().find(|p| p.name == l.parameter))
                .and_then(|p| p.sigma)
                .zip(spec_unit_factor(&l.unit))
                .map(|(s, k)| COVERAGE_FACTOR * s * k)
                .filter(|u| u.is_finite());
            let (acceptance_limit, decision) = match rule {
                Some(rule) => decide(rule, l.abs_value, u, l.limit),
                None => (None, "no decision: no decision rule"),
            };
            ConformityLine {
                quantity: l.quantity.clone(),
                parameter: l.parameter.clone(),
                unit: l.unit.clone(),
                abs_value: l.abs_value,
                expanded_uncertainty: u,
                limit: l.limit,
                acceptance_limit,
                decision: decision.into(),
            }
        })
        .collect();
    let name = file.map_or_else(String::new, |f| f.path.display().to_string());
    let (verdict, statement) = match rule {
        None => (
            "no statement",
            "No statement of conformity is made: the laboratory file declares no decision rule (decision_rule)."
                .to_string(),
        ),
        Some(rule) => {
            let v = if lines.iter().any(|l| l.decision == "does not conform") {
                "does not conform"
            } else if lines.iter().any(|l| l.decision != "conforms") {
                "incomplete"
            } else {
                "conforms"
            };
            let which = match rule {
                DecisionRule::Simple => "simple acceptance",
                DecisionRule::Guarded => "guarded acceptance (w = U)",
            };
            let s = match v {
                "conforms" => format!("The item conforms to the specification {name} under the decision rule of {which}."),
                "does not conform" => format!("The item does not conform to the specification {name} under the decision rule of {which}: see the lines marked 'does not conform'."),
                _ => format!("Conformity to the specification {name} cannot be stated for every limit under the decision rule of {which}: no line fails, but some results are not determined or have no stated uncertainty."),
            };
            (v, s)
        }
    };
    Some(Conformity {
        specification: name,
        specification_fingerprint: file.map_or_else(String::new, |f| f.fingerprint.clone()),
        decision_rule: rule,
        decision_rule_text: rule.map(|r| r.text().to_string()),
        lines,
        verdict: verdict.into(),
        statement,
    })
}

/// Build the certificate of a report: its number, the item, the method,
/// the measurements, the results and exclusions, the before/after table,
/// the traceability, the conformity and the opinions, then the check of
/// every §7.8 clause against what the certificate holds.
pub fn build(r: &Report, inp: &CertificateInputs<'_>) -> Certificate {
    let default_lab = Lab::default();
    let lab = inp.lab.map_or(&default_lab, |(_, l)| l);
    let lab_name = inp
        .lab
        .map_or_else(|| "lab.toml".to_string(), |(p, _)| p.display().to_string());
    let prefix = lab.certificate_prefix.as_deref().unwrap_or(DEFAULT_PREFIX);
    let (number, number_source) = match inp.record_id {
        Some(id) => (format!("{prefix}-{id:06}"), "records-database"),
        None => (derived_number(r, prefix), "dataset-fingerprint"),
    };
    let cal = calibration_of(r);
    let calibrate_unit = r
        .calibration
        .as_ref()
        .and_then(|c| c.calibrate.as_ref())
        .and_then(|d| d.unit.clone());
    let unit: UnitIdentity = r
        .provenance
        .unit
        .clone()
        .or(calibrate_unit.clone())
        .unwrap_or_default();
    let measurements = measurements_of(r, calibrate_unit.as_ref());
    let item = Item {
        description: r.provenance.imu.clone(),
        model: unit.model.clone(),
        serial: unit.serial.clone(),
        lot: unit.lot.clone(),
        condition: lab.item.condition.clone(),
        received: lab.item.received.as_ref().map(|t| t.as_str().to_string()),
    };
    let (results, exclusions) = results_and_exclusions(r, cal);
    let (traceability, warnings) = traceability_of(lab, &measurements);
    let issue_date = inp
        .issue_date
        .clone()
        .or(lab.issue_date.clone())
        .map(|t| t.as_str().to_string());
    let uncertainty_statement = format!(
        "The expanded uncertainty U is the standard uncertainty u multiplied by the coverage factor k = {COVERAGE_FACTOR}, which for a normal distribution corresponds to a coverage probability of approximately 95 % (JCGM 100:2008, §6.2–6.3). u is the 1σ of the least-squares fit: its covariance scaled by √(χ²/dof), from the noise of the step averages propagated through the procedure's model, including the fixture's nuisance angles. Contributions of the reference equipment beyond those are not included. In the heading-sweep table, U is that of one position's latitude error (RMS over the positions)."
    );
    let mut c = Certificate {
        format: "strapcal-certificate",
        format_version: FORMAT_VERSION,
        title: "Calibration certificate".into(),
        number,
        number_source,
        clauses: Vec::new(),
        missing: Vec::new(),
        laboratory: lab.laboratory.clone(),
        customer: lab.customer.clone(),
        item,
        method: method_of(r, cal, lab),
        measurements,
        issue_date,
        results,
        exclusions,
        uncertainty_statement,
        before_after: before_after_of(r),
        traceability,
        conformity: conformity(r, lab.decision_rule),
        opinions: opinions_of(r),
        authoriser: lab.authoriser.clone(),
        statements: vec![ONLY_THE_ITEM.into()],
        warnings,
        report_created_utc: r.provenance.created_utc.clone(),
        paper: r.paper,
    };
    // §7.8 item by item, from what the certificate holds.
    let mut clauses = general_clauses(&c, &lab_name);
    clauses.extend(calibration_clauses(&c, &lab_name));
    c.missing = clauses
        .iter()
        .filter(|c| c.status == "missing")
        .map(|c| format!("§{} {}: not supplied (from {})", c.clause, c.item, c.source))
        .collect();
    c.clauses = clauses;
    c
}

/// Measurements: the primary dataset's conditions (the report's
/// provenance) and the calibration's (the calibrate document), one per
/// dataset read.
fn measurements_of(r: &Report, calibrate_unit: Option<&UnitIdentity>) -> Vec<Measurement> {
    let mut measurements = Vec::new();
    for d in &r.provenance.datasets {
        let cond = if d.role == "sweep" {
            r.provenance
                .unit
                .as_ref()
                .and_then(|u| u.conditions.clone())
        } else {
            calibrate_unit
                .and_then(|u| u.conditions.clone())
                .or_else(|| {
                    r.provenance
                        .unit
                        .as_ref()
                        .filter(|_| !r.summary.has_sweep)
                        .and_then(|u| u.conditions.clone())
                })
        }
        .unwrap_or_default();
        measurements.push(Measurement {
            role: d.role.to_string(),
            fingerprint: d.fingerprint.clone(),
            date: cond.date.as_ref().map(|t| t.as_str().to_string()),
            temperature_c: cond.temperature_c,
            operator: cond.operator.clone(),
            station: cond.station.clone(),
        });
    }
    measurements
}

/// The method: the datasets' procedures (each once, in order), the
/// calibration's fixture and model, the laboratory's method document and
/// the software.
fn method_of(r: &Report, cal: Option<&CalibrationFile>, lab: &Lab) -> Method {
    let mut procedures: Vec<String> = Vec::new();
    for d in &r.provenance.datasets {
        if !procedures.contains(&d.procedure) {
            procedures.push(d.procedure.clone());
        }
    }
    Method {
        procedures,
        fixture: cal.map(|c| {
            match c.fixture() {
                crate::calibrate::file::Fixture::Table => "table",
                crate::calibrate::file::Fixture::Free => "free",
            }
            .to_string()
        }),
        model: cal.map(|c| c.model.to_string()),
        document: lab.method_document.clone(),
        software: format!(
            "strapcal {} (commit {})",
            r.provenance.strapcal_version, r.provenance.git_commit
        ),
    }
}

/// Results: every determined sensor parameter with its U (k = 2); the
/// rest (nuisance angles, parameters not determined or without σ) and
/// every data warning as exclusions (§7.8.2.1 n).
fn results_and_exclusions(
    r: &Report,
    cal: Option<&CalibrationFile>,
) -> (Vec<ResultLine>, Vec<String>) {
    let mut results = Vec::new();
    let mut exclusions = Vec::new();
    if let Some(c) = cal {
        for p in &c.parameters {
            let (unit, k) = display_of(&p.name, &p.unit, r.parameter_units);
            let determined = p.observable && p.determined && !p.held_at_prior;
            let sensor = p.name.starts_with("gyro.") || p.name.starts_with("accel.");
            match p.sigma.filter(|s| s.is_finite()) {
                Some(s) if !sensor && determined && p.value.is_finite() => exclusions.push(format!(
                    "{}: a nuisance angle of the fixture or the mounting ({} ± {} {unit}, k = 2), not a property of the item; not reported as a result",
                    p.name,
                    signed(p.value * k),
                    unsigned(COVERAGE_FACTOR * s * k)
                )),
                _ if !sensor => exclusions.push(format!(
                    "{}: a nuisance angle of the fixture or the mounting, not determined; not reported",
                    p.name
                )),
                Some(s) if determined && p.value.is_finite() => results.push(ResultLine {
                    parameter: p.name.clone(),
                    unit: unit.to_string(),
                    value: p.value * k,
                    expanded_uncertainty: COVERAGE_FACTOR * s * k,
                    coverage_factor: COVERAGE_FACTOR,
                }),
                _ if determined => exclusions.push(format!(
                    "{}: determined, but no uncertainty is available; not reported",
                    p.name
                )),
                _ if p.held_at_prior => exclusions.push(format!(
                    "{}: not determined by the procedure (held at its prior value 0); not reported",
                    p.name
                )),
                _ => exclusions.push(format!(
                    "{}: not determined individually by the procedure (only a combination is); not reported",
                    p.name
                )),
            }
        }
    }
    for w in &r.summary.attention.warnings {
        exclusions.push(format!(
            "deviation noted in the data ({}): {}",
            w.source, w.text
        ));
    }
    (results, exclusions)
}

/// The RMS latitude error over the heading sweep before and after the
/// calibration, each with its U (k = 2).
fn before_after_of(r: &Report) -> Vec<BeforeAfter> {
    r.sweep
        .as_ref()
        .map(|s| {
            let sr = &s.report;
            let after_u = match (sr.noise_sigma_rms_arcmin, sr.calibration_sigma_rms_arcmin) {
                (Some(n), Some(c)) => Some(COVERAGE_FACTOR * n.hypot(c)),
                (Some(n), None) => Some(COVERAGE_FACTOR * n),
                _ => None,
            };
            vec![BeforeAfter {
                quantity: "RMS latitude error over the heading sweep".into(),
                unit: "arcmin".into(),
                before: sr.rms_before_arcmin,
                before_u: sr.noise_sigma_rms_arcmin.map(|n| COVERAGE_FACTOR * n),
                after: sr.rms_after_arcmin,
                after_u: sr.rms_after_arcmin.and(after_u),
            }]
        })
        .unwrap_or_default()
}

/// Traceability: the reference equipment of the stations the measurements
/// name, the stations without one, and the references overdue at a
/// measurement (also returned as the certificate's warnings).
fn traceability_of(lab: &Lab, measurements: &[Measurement]) -> (Traceability, Vec<String>) {
    let mut references: Vec<Reference> = Vec::new();
    let mut unknown_stations = Vec::new();
    let mut overdue = Vec::new();
    let mut warnings = Vec::new();
    for m in measurements {
        let Some(st) = &m.station else { continue };
        match lab.reference.iter().find(|x| x.station == *st) {
            Some(rf) => {
                if !references.contains(rf) {
                    references.push(rf.clone());
                }
                let taken = m
                    .date
                    .as_deref()
                    .and_then(|d| Timestamp::parse(d).ok())
                    .map(|t| t.unix_s());
                if let (Some(due), Some(t)) = (&rf.due, taken) {
                    if due.unix_s() < t {
                        let w = format!(
                            "the calibration of reference {st} was due {} before the measurement of {}",
                            due.as_str(),
                            m.date.as_deref().unwrap_or("")
                        );
                        if !overdue.contains(&w) {
                            warnings.push(w.clone());
                            overdue.push(w);
                        }
                    }
                }
            }
            None => {
                if !unknown_stations.contains(st) {
                    unknown_stations.push(st.clone());
                }
            }
        }
    }
    let traceability = Traceability {
        references,
        unknown_stations,
        overdue,
    };
    (traceability, warnings)
}

/// Opinions: the qualification's verdict and the misfit check's flag.
fn opinions_of(r: &Report) -> Vec<String> {
    let mut opinions = Vec::new();
    if let (Some(v), Some(reason)) = (
        &r.summary.qualification_verdict,
        &r.summary.qualification_reason,
    ) {
        opinions.push(format!(
            "Qualification against a latitude target: {v} — {reason}"
        ));
    }
    if let Some(true) = r.summary.attention.misfit_flagged {
        if let Some(s) = &r.summary.attention.misfit_summary {
            opinions.push(format!("The fit's misfit check flags the data: {s}"));
        }
    }
    opinions
}

fn clause_item(
    clause: &'static str,
    item: &'static str,
    ok: Option<bool>,
    source: String,
) -> ClauseItem {
    ClauseItem {
        clause,
        item,
        status: match ok {
            Some(true) => "present",
            Some(false) => "missing",
            None => "not-applicable",
        },
        source,
    }
}

/// ISO/IEC 17025:2017 §7.8.2.1 a–p (every report): whether the
/// certificate holds each item, and where it comes from. A linear list of
/// sixteen independent clause rows; splitting it would only move lines.
fn general_clauses(c: &Certificate, lab_name: &str) -> Vec<ClauseItem> {
    let mut clauses = Vec::new();
    let mut add = |clause, item, ok, source| clauses.push(clause_item(clause, item, ok, source));
    add("7.8.2.1 a", "title", Some(true), "fixed".into());
    add(
        "7.8.2.1 b",
        "name and address of the laboratory",
        Some(present(&c.laboratory.name) && present(&c.laboratory.address)),
        format!("[laboratory] name, address in {lab_name}"),
    );
    add(
        "7.8.2.1 c",
        "place of calibration",
        Some(present(&c.laboratory.place_of_calibration)),
        format!("[laboratory] place_of_calibration in {lab_name}"),
    );
    add(
        "7.8.2.1 d",
        "unique identification on every page, page x of y, end of certificate",
        Some(true),
        match c.number_source {
            "records-database" => "the record number (--record)".into(),
            _ => "derived from the dataset fingerprints".into(),
        },
    );
    add(
        "7.8.2.1 e",
        "name and contact information of the customer",
        Some(present(&c.customer.name) && present(&c.customer.contact)),
        format!("[customer] name, contact in {lab_name}"),
    );
    add(
        "7.8.2.1 f",
        "identification of the method",
        Some(!c.method.procedures.is_empty() && c.method.model.is_some()),
        "the datasets' procedure, the calibration's fixture and model".into(),
    );
    add(
        "7.8.2.1 g",
        "description and unambiguous identification of the item (model, serial)",
        Some(present(&c.item.model) && present(&c.item.serial)),
        "manifest model, serial".into(),
    );
    add(
        "7.8.2.1 h",
        "date of receipt of the item",
        c.item.received.as_ref().map(|_| true),
        format!("[item] received in {lab_name} (where critical)"),
    );
    add(
        "7.8.2.1 i",
        "date(s) of the measurements",
        Some(!c.measurements.is_empty() && c.measurements.iter().all(|m| m.date.is_some())),
        "manifest [conditions] date of every dataset".into(),
    );
    add(
        "7.8.2.1 j",
        "date of issue",
        Some(c.issue_date.is_some()),
        format!("--issue-date, else issue_date in {lab_name}"),
    );
    add(
        "7.8.2.1 k",
        "sampling plan",
        None,
        "no sampling: the item itself is calibrated".into(),
    );
    add(
        "7.8.2.1 l",
        "statement that the results relate only to the item calibrated",
        Some(true),
        "fixed".into(),
    );
    add(
        "7.8.2.1 m",
        "results with units",
        Some(!c.results.is_empty()),
        "the calibration's determined parameters".into(),
    );
    add(
        "7.8.2.1 n",
        "deviations from, additions to or exclusions from the method",
        Some(true),
        "parameters not determined, data warnings".into(),
    );
    add(
        "7.8.2.1 o",
        "person authorising the certificate (name, function)",
        Some(present(&c.authoriser.name) && present(&c.authoriser.function)),
        format!("[authoriser] name, function in {lab_name}"),
    );
    add(
        "7.8.2.1 p",
        "results from external providers",
        None,
        "none: every result is the laboratory's".into(),
    );
    clauses
}

/// ISO/IEC 17025:2017 §7.8.4.1 a–f (calibration certificates).
fn calibration_clauses(c: &Certificate, lab_name: &str) -> Vec<ClauseItem> {
    let mut clauses = Vec::new();
    let mut add = |clause, item, ok, source| clauses.push(clause_item(clause, item, ok, source));
    add(
        "7.8.4.1 a",
        "measurement uncertainty (U, k = 2) beside every result",
        Some(!c.results.is_empty()),
        "the fit's covariance".into(),
    );
    add(
        "7.8.4.1 b",
        "environmental conditions",
        Some(
            !c.measurements.is_empty() && c.measurements.iter().all(|m| m.temperature_c.is_some()),
        ),
        "manifest [conditions] temperature_c".into(),
    );
    add(
        "7.8.4.1 c",
        "metrological traceability (reference equipment, certificate, due date)",
        Some(
            !c.measurements.is_empty()
                && c.measurements.iter().all(|m| m.station.is_some())
                && c.traceability.unknown_stations.is_empty()
                && c.traceability
                    .references
                    .iter()
                    .all(|x| present(&x.certificate) && x.due.is_some()),
        ),
        format!(
            "manifest [conditions] station and its [[reference]] (certificate, due) in {lab_name}"
        ),
    );
    add(
        "7.8.4.1 d",
        "results before and after adjustment",
        (!c.before_after.is_empty()).then_some(true),
        "the heading sweep, uncalibrated and calibrated".into(),
    );
    add(
        "7.8.4.1 e",
        "statement of conformity with the decision rule",
        c.conformity.as_ref().map(|c| c.decision_rule.is_some()),
        format!("--spec and decision_rule in {lab_name}"),
    );
    add(
        "7.8.4.1 f",
        "opinions and interpretations",
        (!c.opinions.is_empty()).then_some(true),
        "the qualification and the misfit check".into(),
    );
    clauses
}

// ---------------------------------------------------------------------
// Rendering: one neutral list of sections, written as HTML and Markdown.

enum Part {
    Para(String),
    KeyValues(Vec<(String, String)>),
    Table {
        headers: Vec<&'static str>,
        numeric: Vec<bool>,
        rows: Vec<Vec<String>>,
    },
}

struct Sect {
    title: String,
    parts: Vec<Part>,
}

fn or_missing(v: &Option<String>) -> String {
    match v.as_deref() {
        Some(t) if !t.trim().is_empty() => t.to_string(),
        _ => "MISSING".into(),
    }
}

fn kv(k: &str, v: String) -> (String, String) {
    (k.to_string(), v)
}

/// The certificate's sections in print order.
fn sections(c: &Certificate) -> Vec<Sect> {
    let mut s = vec![
        laboratory_section(c),
        item_section(c),
        method_section(c),
        dates_section(c),
        results_section(c),
    ];
    s.extend(before_after_section(c));
    s.extend([
        exclusions_section(c),
        traceability_section(c),
        conformity_section(c),
        opinions_section(c),
        authorisation_section(c),
    ]);
    s
}

/// The laboratory and the customer (§7.8.2.1 b, c, e).
fn laboratory_section(c: &Certificate) -> Sect {
    Sect {
        title: "Laboratory and customer (§7.8.2.1 b, c, e)".into(),
        parts: vec![Part::KeyValues(vec![
            kv("Laboratory", or_missing(&c.laboratory.name)),
            kv("Address", or_missing(&c.laboratory.address)),
            kv(
                "Place of calibration",
                or_missing(&c.laboratory.place_of_calibration),
            ),
            kv(
                "Accreditation",
                c.laboratory
                    .accreditation
                    .clone()
                    .unwrap_or_else(|| "—".into()),
            ),
            kv("Customer", or_missing(&c.customer.name)),
            kv("Customer contact", or_missing(&c.customer.contact)),
        ])],
    }
}

/// The item calibrated (§7.8.2.1 g, h).
fn item_section(c: &Certificate) -> Sect {
    Sect {
        title: "Item calibrated (§7.8.2.1 g, h)".into(),
        parts: vec![Part::KeyValues(vec![
            kv("Description", c.item.description.clone()),
            kv("Model", or_missing(&c.item.model)),
            kv("Serial number", or_missing(&c.item.serial)),
            kv("Lot", c.item.lot.clone().unwrap_or_else(|| "—".into())),
            kv(
                "Condition on receipt",
                c.item
                    .condition
                    .clone()
                    .unwrap_or_else(|| "not stated".into()),
            ),
            kv(
                "Date of receipt",
                c.item
                    .received
                    .clone()
                    .unwrap_or_else(|| "not stated".into()),
            ),
        ])],
    }
}

/// The method (§7.8.2.1 f).
fn method_section(c: &Certificate) -> Sect {
    Sect {
        title: "Method (§7.8.2.1 f)".into(),
        parts: vec![Part::KeyValues(vec![
            kv(
                "Procedure",
                if c.method.procedures.is_empty() {
                    "MISSING".into()
                } else {
                    c.method.procedures.join(", ")
                },
            ),
            kv("Fixture", or_missing(&c.method.fixture)),
            kv("Model", or_missing(&c.method.model)),
            kv(
                "Method document",
                c.method.document.clone().unwrap_or_else(|| "—".into()),
            ),
            kv("Software", c.method.software.clone()),
        ])],
    }
}

/// The dates and environmental conditions of every measurement (§7.8.2.1 i, j; §7.8.4.1 b).
fn dates_section(c: &Certificate) -> Sect {
    let mut dates = Vec::new();
    for m in &c.measurements {
        let which = format!("{} dataset {}", m.role, m.fingerprint);
        dates.push(kv(
            &format!("Date of measurement ({which})"),
            or_missing(&m.date),
        ));
        dates.push(kv(
            &format!("Temperature ({which})"),
            match m.temperature_c {
                Some(t) if t.is_finite() => format!("{t} °C", t = fixed(t, 1)),
                _ => "MISSING".into(),
            },
        ));
        dates.push(kv(
            &format!("Operator ({which})"),
            m.operator.clone().unwrap_or_else(|| "—".into()),
        ));
        dates.push(kv(&format!("Station ({which})"), or_missing(&m.station)));
    }
    dates.push(kv("Date of issue", or_missing(&c.issue_date)));
    Sect {
        title: "Dates and environmental conditions (§7.8.2.1 i, j; §7.8.4.1 b)".into(),
        parts: vec![Part::KeyValues(dates)],
    }
}

/// The results with their expanded uncertainty (§7.8.2.1 m; §7.8.4.1 a).
fn results_section(c: &Certificate) -> Sect {
    let mut results = vec![Part::Table {
        headers: vec!["parameter", "value", "U (k = 2)", "unit"],
        numeric: vec![false, true, true, false],
        rows: c
            .results
            .iter()
            .map(|r| {
                vec![
                    r.parameter.clone(),
                    signed(r.value),
                    format!("± {}", unsigned(r.expanded_uncertainty)),
                    r.unit.clone(),
                ]
            })
            .collect(),
    }];
    results.push(Part::Para(c.uncertainty_statement.clone()));
    Sect {
        title: "Results with expanded uncertainty (§7.8.2.1 m; §7.8.4.1 a)".into(),
        parts: results,
    }
}

/// The results before and after adjustment, with a heading sweep (§7.8.4.1 d).
fn before_after_section(c: &Certificate) -> Option<Sect> {
    if c.before_after.is_empty() {
        return None;
    }
    Some(Sect {
        title: "Results before and after adjustment (§7.8.4.1 d)".into(),
        parts: vec![Part::Table {
            headers: vec![
                "quantity",
                "before",
                "U (k = 2) before",
                "after",
                "U (k = 2) after",
                "unit",
            ],
            numeric: vec![false, true, true, true, true, false],
            rows: c
                .before_after
                .iter()
                .map(|b| {
                    vec![
                        b.quantity.clone(),
                        unsigned(b.before),
                        b.before_u
                            .map_or_else(|| "—".into(), |u| format!("± {}", unsigned(u))),
                        unsigned_opt(b.after),
                        b.after_u
                            .map_or_else(|| "—".into(), |u| format!("± {}", unsigned(u))),
                        b.unit.clone(),
                    ]
                })
                .collect(),
        }],
    })
}

/// Deviations, additions and exclusions (§7.8.2.1 n).
fn exclusions_section(c: &Certificate) -> Sect {
    Sect {
        title: "Deviations, additions and exclusions (§7.8.2.1 n)".into(),
        parts: vec![Part::Para(if c.exclusions.is_empty() {
            "None.".into()
        } else {
            c.exclusions.join(" · ")
        })],
    }
}

/// Metrological traceability: the reference equipment (§7.8.4.1 c).
fn traceability_section(c: &Certificate) -> Sect {
    let mut trace = Vec::new();
    if c.traceability.references.is_empty() {
        trace.push(Part::Para(
            "MISSING: no reference equipment identified (a manifest [conditions] station with its [[reference]] in the laboratory file).".into(),
        ));
    } else {
        trace.push(Part::Para(
            "The results are metrologically traceable through the reference equipment below, calibrated as stated.".into(),
        ));
        trace.push(Part::Table {
            headers: vec![
                "station",
                "description",
                "certificate",
                "traceable to",
                "calibration due",
            ],
            numeric: vec![false; 5],
            rows: c
                .traceability
                .references
                .iter()
                .map(|r| {
                    vec![
                        r.station.clone(),
                        r.description.clone().unwrap_or_else(|| "—".into()),
                        or_missing(&r.certificate),
                        r.traceable_to.clone().unwrap_or_else(|| "—".into()),
                        r.due
                            .as_ref()
                            .map_or_else(|| "MISSING".into(), |d| d.as_str().to_string()),
                    ]
                })
                .collect(),
        });
    }
    for st in &c.traceability.unknown_stations {
        trace.push(Part::Para(format!(
            "MISSING: station '{st}' has no [[reference]] in the laboratory file."
        )));
    }
    for w in &c.traceability.overdue {
        trace.push(Part::Para(format!("WARNING: {w}.")));
    }
    Sect {
        title: "Metrological traceability (§7.8.4.1 c)".into(),
        parts: trace,
    }
}

/// The statement of conformity with the decision rule (§7.8.4.1 e; §7.8.6).
fn conformity_section(c: &Certificate) -> Sect {
    let conf = match &c.conformity {
        None => vec![Part::Para(
            "No specification was given: no statement of conformity is made.".into(),
        )],
        Some(k) => {
            let mut p = vec![
                Part::KeyValues(vec![
                    kv(
                        "Specification",
                        format!("{} ({})", k.specification, k.specification_fingerprint),
                    ),
                    kv(
                        "Decision rule",
                        k.decision_rule_text.clone().unwrap_or_else(|| {
                            "MISSING (decision_rule in the laboratory file)".into()
                        }),
                    ),
                ]),
                Part::Table {
                    headers: vec![
                        "quantity",
                        "parameter",
                        "|value|",
                        "U (k = 2)",
                        "limit",
                        "acceptance limit",
                        "decision",
                    ],
                    numeric: vec![false, false, true, true, true, true, false],
                    rows: k
                        .lines
                        .iter()
                        .map(|l| {
                            vec![
                                l.quantity.clone(),
                                l.parameter.clone(),
                                format!("{} {}", unsigned_opt(l.abs_value), l.unit),
                                l.expanded_uncertainty.map_or_else(
                                    || "—".into(),
                                    |u| format!("± {} {}", unsigned(u), l.unit),
                                ),
                                format!("{} {}", unsigned(l.limit), l.unit),
                                l.acceptance_limit.map_or_else(
                                    || "—".into(),
                                    |a| format!("{} {}", unsigned(a), l.unit),
                                ),
                                l.decision.clone(),
                            ]
                        })
                        .collect(),
                },
            ];
            p.push(Part::Para(k.statement.clone()));
            p
        }
    };
    Sect {
        title: "Statement of conformity (§7.8.4.1 e; §7.8.6)".into(),
        parts: conf,
    }
}

/// Opinions and interpretations (§7.8.4.1 f).
fn opinions_section(c: &Certificate) -> Sect {
    Sect {
        title: "Opinions and interpretations (§7.8.4.1 f)".into(),
        parts: vec![Part::Para(if c.opinions.is_empty() {
            "None.".into()
        } else {
            c.opinions.join(" ")
        })],
    }
}

/// The statements and the authorisation (§7.8.2.1 l, o).
fn authorisation_section(c: &Certificate) -> Sect {
    Sect {
        title: "Statements and authorisation (§7.8.2.1 l, o)".into(),
        parts: vec![
            Part::Para(c.statements.join(" ")),
            Part::Para("This certificate shall not be reproduced except in full without the written approval of the laboratory.".into()),
            Part::KeyValues(vec![
                kv("Authorised by", or_missing(&c.authoriser.name)),
                kv("Function", or_missing(&c.authoriser.function)),
                kv("Signature", String::new()),
            ]),
        ],
    }
}

fn end_mark(c: &Certificate) -> String {
    format!("— End of certificate {} —", c.number)
}

const CSS: &str = r#"
:root { color-scheme: light; }
body { font-family: "DejaVu Sans", sans-serif; font-size: 10pt; line-height: 1.35; color: #111; background: #fff; max-width: 190mm; margin: 12mm auto; padding: 0 6mm; }
h1 { font-size: 17pt; margin: 0 0 1mm 0; }
h2 { font-size: 12pt; border-bottom: 1.2pt solid #333; padding-bottom: 0.8mm; margin: 6mm 0 2mm 0; break-after: avoid; }
p.number { font-size: 11pt; margin: 0 0 3mm 0; }
table { border-collapse: collapse; width: 100%; table-layout: fixed; margin: 1mm 0 3mm 0; font-size: 8.5pt; }
th, td { border: 0.5pt solid #999; padding: 1mm 1.5mm; vertical-align: top; text-align: left; overflow-wrap: anywhere; word-break: break-word; }
th { background: #eee; }
td.num { text-align: right; font-variant-numeric: tabular-nums; }
table.kv th { width: 30%; background: #f4f4f4; font-weight: normal; }
tr { break-inside: avoid; page-break-inside: avoid; }
thead { display: table-header-group; }
div.missing { border: 1.5pt solid #900; padding: 1mm 3mm; margin: 2mm 0 4mm 0; }
div.missing ul { margin: 1mm 0; padding-left: 5mm; }
p.end { text-align: center; font-weight: bold; margin-top: 8mm; }
p.running { display: none; }
@page { size: PAPER; margin: 20mm 12mm 18mm 12mm;
  @top-left { content: "NUMBER"; font-family: "DejaVu Sans", sans-serif; font-size: 8pt; }
  @top-right { content: "TITLE"; font-family: "DejaVu Sans", sans-serif; font-size: 8pt; }
  @bottom-right { content: "page " counter(page) " of " counter(pages); font-family: "DejaVu Sans", sans-serif; font-size: 8pt; }
  @bottom-left { content: "NUMBER"; font-family: "DejaVu Sans", sans-serif; font-size: 8pt; }
}
@media print {
  body { max-width: none; margin: 0; padding: 0; font-size: 9.5pt; }
}
"#;

/// A string for a CSS `content` value (quotes and backslashes escaped,
/// anything outside printable ASCII as a CSS escape).
fn css_string(s: &str) -> String {
    let mut o = String::new();
    for ch in s.chars() {
        match ch {
            '"' | '\\' => {
                o.push('\\');
                o.push(ch);
            }
            ' '..='~' if ch != '<' && ch != '>' && ch != '&' => o.push(ch),
            _ => {
                // The space ends the escape (CSS Syntax §4.3.7) and is consumed.
                let _ = write!(o, "\\{:06X} ", ch as u32);
            }
        }
    }
    o
}

/// Render the certificate as one self-contained HTML document. In print
/// (Chromium's PDF) every page carries the certificate number and "page x
/// of y" in its margins (CSS paged media, `@page` margin boxes and the
/// `page`/`pages` counters).
pub fn render_html(c: &Certificate) -> String {
    let number_line = format!("Certificate No. {}", c.number);
    let css = CSS
        .replace("size: PAPER;", &format!("size: {};", c.paper.css()))
        .replace("\"NUMBER\"", &format!("\"{}\"", css_string(&number_line)))
        .replace(
            "\"TITLE\"",
            &format!(
                "\"{}\"",
                css_string(&format!("{} — {}", c.title, c.item.description))
            ),
        );
    let mut out = String::new();
    let _ = write!(
        out,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n<title>{} {}</title>\n<style>{}</style>\n</head>\n<body>\n",
        escape(&c.title),
        escape(&c.number),
        css
    );
    let _ = writeln!(
        out,
        "<header>\n<h1>{} (§7.8.2.1 a)</h1>\n<p class=\"number\">{} (§7.8.2.1 d)</p>\n</header>",
        escape(&c.title),
        escape(&number_line)
    );
    if !c.missing.is_empty() {
        out.push_str("<div class=\"missing\" role=\"note\">\n<h2>Items of ISO/IEC 17025:2017 §7.8 missing from this certificate</h2>\n<ul>\n");
        for m in &c.missing {
            let _ = writeln!(out, "<li>{}</li>", escape(m));
        }
        out.push_str("</ul>\n</div>\n");
    }
    for w in &c.warnings {
        let _ = writeln!(out, "<p><strong>Warning:</strong> {}</p>", escape(w));
    }
    for s in sections(c) {
        let _ = writeln!(out, "<section>\n<h2>{}</h2>", escape(&s.title));
        for p in &s.parts {
            match p {
                Part::Para(t) => {
                    let _ = writeln!(out, "<p>{}</p>", escape(t));
                }
                Part::KeyValues(kv) => {
                    out.push_str("<table class=\"kv\">\n<tbody>\n");
                    for (k, v) in kv {
                        let _ = writeln!(
                            out,
                            "<tr><th scope=\"row\">{}</th><td>{}</td></tr>",
                            escape(k),
                            escape(v)
                        );
                    }
                    out.push_str("</tbody>\n</table>\n");
                }
                Part::Table {
                    headers,
                    numeric,
                    rows,
                } => {
                    out.push_str("<table>\n<thead><tr>");
                    for h in headers {
                        let _ = write!(out, "<th>{}</th>", escape(h));
                    }
                    out.push_str("</tr></thead>\n<tbody>\n");
                    for r in rows {
                        out.push_str("<tr>");
                        for (i, cell) in r.iter().enumerate() {
                            let class = if numeric.get(i).copied().unwrap_or(false) {
                                " class=\"num\""
                            } else {
                                ""
                            };
                            let _ = write!(out, "<td{class}>{}</td>", escape(cell));
                        }
                        out.push_str("</tr>\n");
                    }
                    out.push_str("</tbody>\n</table>\n");
                }
            }
        }
        out.push_str("</section>\n");
    }
    let _ = writeln!(out, "<p class=\"end\">{}</p>", escape(&end_mark(c)));
    out.push_str("</body>\n</html>\n");
    out
}

/// Render the certificate as Markdown (one page: the number at the top
/// and in the end mark).
pub fn render_markdown(c: &Certificate) -> String {
    use super::markdown::escape as md;
    let mut out = String::new();
    let _ = writeln!(out, "# {} (§7.8.2.1 a)\n", md(&c.title));
    let _ = writeln!(out, "Certificate No. {} (§7.8.2.1 d)\n", md(&c.number));
    if !c.missing.is_empty() {
        let _ = writeln!(
            out,
            "> **Items of ISO/IEC 17025:2017 §7.8 missing from this certificate**\n>"
        );
        for m in &c.missing {
            let _ = writeln!(out, "> - {}", md(m));
        }
        out.push('\n');
    }
    for w in &c.warnings {
        let _ = writeln!(out, "**Warning:** {}\n", md(w));
    }
    let row = |out: &mut String, cells: &[String]| {
        out.push('|');
        for cell in cells {
            let _ = write!(out, " {} |", md(cell));
        }
        out.push('\n');
    };
    for s in sections(c) {
        let _ = writeln!(out, "## {}\n", md(&s.title));
        for p in &s.parts {
            match p {
                Part::Para(t) => {
                    let _ = writeln!(out, "{}\n", md(t));
                }
                Part::KeyValues(kv) => {
                    out.push_str("| | |\n|---|---|\n");
                    for (k, v) in kv {
                        row(&mut out, &[k.clone(), v.clone()]);
                    }
                    out.push('\n');
                }
                Part::Table {
                    headers,
                    numeric,
                    rows,
                } => {
                    let h: Vec<String> = headers.iter().map(|h| h.to_string()).collect();
                    row(&mut out, &h);
                    out.push('|');
                    for i in 0..headers.len() {
                        out.push_str(if numeric.get(i).copied().unwrap_or(false) {
                            "---:|"
                        } else {
                            "---|"
                        });
                    }
                    out.push('\n');
                    for r in rows {
                        row(&mut out, r);
                    }
                    out.push('\n');
                }
            }
        }
    }
    let _ = writeln!(out, "**{}**", md(&end_mark(c)));
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn guarded_acceptance_narrows_the_zone() {
        // ILAC-G8:09/2019 with w = U: limit 10, U 1 → acceptance limit 9.
        assert_eq!(
            decide(DecisionRule::Guarded, Some(9.5), Some(1.0), 10.0),
            (Some(9.0), "does not conform")
        );
        assert_eq!(
            decide(DecisionRule::Simple, Some(9.5), Some(1.0), 10.0),
            (Some(10.0), "conforms")
        );
        assert_eq!(
            decide(DecisionRule::Guarded, Some(8.5), Some(1.0), 10.0).1,
            "conforms"
        );
        assert_eq!(
            decide(DecisionRule::Guarded, Some(8.5), None, 10.0).1,
            "no decision: U not known"
        );
    }

    #[test]
    fn lab_file_errors_are_located() {
        let p = Path::new("lab.toml");
        let e = Lab::from_toml_str("decision_rule = \"lenient\"\n", p).unwrap_err();
        assert!(e.to_string().contains("lab.toml:1"), "{e}");
        let e = Lab::from_toml_str("[laboratory]\nname = \"x\"\nfax = 1\n", p).unwrap_err();
        assert!(e.to_string().contains("lab.toml:3"), "{e}");
        let e = Lab::from_toml_str("issue_date = \"16/06/2026\"\n", p).unwrap_err();
        assert!(e.to_string().contains("lab.toml:1"), "{e}");
        assert!(Lab::from_toml_str("certificate_prefix = \"a b\"\n", p).is_err());
        let ok = Lab::from_toml_str(
            "decision_rule = \"guarded\"\nissue_date = 2026-06-16\n[[reference]]\nstation = \"T-2\"\ndue = \"2027-01-31\"\n",
            p,
        )
        .unwrap();
        assert_eq!(ok.decision_rule, Some(DecisionRule::Guarded));
        assert_eq!(ok.reference[0].due.as_ref().unwrap().as_str(), "2027-01-31");
    }

    #[test]
    fn css_strings_are_escaped() {
        assert_eq!(css_string("a\"b"), "a\\\"b");
        assert_eq!(css_string("№ 1"), "\\002116  1");
    }
}

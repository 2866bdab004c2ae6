//! `strapcal records migrate|list`: bring a records database's schema up
//! to date, and list its records (`--serial`, `--lot`, `--since`;
//! `--json` the stable document, SI values with their units).

use crate::cli::args::DbArgs;
use crate::cli::output::{emit, KeyOrder};
use serde::Serialize;
use std::fmt::Write as _;
use strapcal::dataset::conditions::Timestamp;
use strapcal::error::{Error, Location, Result};
use strapcal::io::number_format::fixed;
use strapcal::records::{Filter, Migrated, Record, Target};

/// Arguments of `strapcal records`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// What to do.
    #[command(subcommand)]
    pub action: Action,
}

/// `records` actions.
#[derive(Debug, clap::Subcommand)]
pub enum Action {
    /// Apply the schema migrations not yet applied (also done on first use).
    Migrate {
        #[command(flatten)]
        db: DbArgs,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
    /// List the records.
    List {
        #[command(flatten)]
        db: DbArgs,
        /// Only this serial.
        #[arg(long)]
        serial: Option<String>,
        /// Only this lot.
        #[arg(long)]
        lot: Option<String>,
        /// Only runs whose data were taken (else recorded) at or after this RFC 3339 date.
        #[arg(long)]
        since: Option<String>,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
}

/// `strapcal records list --json`.
#[derive(Debug, Serialize)]
struct ListDoc {
    format: &'static str,
    format_version: u32,
    backend: &'static str,
    records: Vec<Record>,
}

/// Run `strapcal records`.
pub fn run(a: &Args) -> Result<()> {
    match &a.action {
        Action::Migrate { db, json } => {
            let t = db.target()?;
            // `open` migrates; a second `migrate` reports what it found.
            let mut s = match &t {
                Target::Sqlite(p) => Box::new(strapcal::records::sqlite::SqliteStore::open(p)?)
                    as Box<dyn strapcal::records::Store>,
                Target::Postgres(u) => {
                    Box::new(strapcal::records::postgres::PostgresStore::connect(u)?)
                }
            };
            let m: Migrated = s.migrate()?;
            emit(&m, *json, KeyOrder::Declared, |m| migrate_text(m, &t))
        }
        Action::List {
            db,
            serial,
            lot,
            since,
            json,
        } => {
            let since_unix_s = since
                .as_deref()
                .map(|s| {
                    Timestamp::parse(s)
                        .map(|t| t.unix_s())
                        .map_err(|m| Error::input(Location::argument("since"), m))
                })
                .transpose()?;
            let t = db.target()?;
            let mut s = strapcal::records::open(&t)?;
            let records = s.list(&Filter {
                serial: serial.clone(),
                lot: lot.clone(),
                since_unix_s,
                command: None,
            })?;
            let doc = ListDoc {
                format: "strapcal-records",
                format_version: 1,
                backend: s.backend(),
                records,
            };
            emit(&doc, *json, KeyOrder::Declared, list_text)
        }
    }
}

/// The text of `records migrate`: the schema versions and what was applied.
fn migrate_text(m: &Migrated, t: &Target) -> String {
    if m.applied.is_empty() {
        format!(
            "{} {}: schema at version {}, nothing to apply\n",
            m.backend,
            t.display(),
            m.to_version
        )
    } else {
        format!(
            "{} {}: schema {} → {} ({})\n",
            m.backend,
            t.display(),
            m.from_version,
            m.to_version,
            m.applied.join("; ")
        )
    }
}

/// The text of `records list`: one row per record and the count.
fn list_text(doc: &ListDoc) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:>6}  {:<22} {:<14} {:<12} {:<10} {:<18} {:<9} {:>6}",
        "id", "date", "serial", "lot", "command", "procedure", "verdict", "params"
    );
    for r in &doc.records {
        let _ = writeln!(
            s,
            "{:>6}  {:<22} {:<14} {:<12} {:<10} {:<18} {:<9} {:>6}",
            r.id,
            r.run.taken_at.as_deref().unwrap_or(&r.recorded_at),
            r.run.serial.as_deref().unwrap_or("—"),
            r.run.lot.as_deref().unwrap_or("—"),
            r.run.command,
            r.run.procedure,
            r.run.verdict.as_deref().unwrap_or("—"),
            r.run.parameters.len()
        );
    }
    let n = doc.records.len();
    let _ = writeln!(
        s,
        "{} record{}",
        fixed(n as f64, 0),
        if n == 1 { "" } else { "s" }
    );
    s
}

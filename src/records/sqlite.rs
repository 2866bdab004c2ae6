//! The SQLite backend (rusqlite, SQLite compiled in): one file, WAL
//! journal (readers never block the writer), a busy timeout so concurrent
//! writers wait instead of failing, every write in a `BEGIN IMMEDIATE`
//! transaction (the write lock is taken first, so two writers cannot
//! deadlock on a read-to-write upgrade).

use super::schema::{MIGRATIONS, ORDER, RUN_COLUMNS, SCHEMA_TABLE};
use super::{
    db_error, now_unix_s, Filter, Inserted, Migrated, NewRecord, NewRecordSummary, Record,
    RecordFigure, RecordParameter, Store,
};
use crate::dataset::conditions::Timestamp;
use crate::error::{Error, Location, Result};
use rusqlite::{params, params_from_iter, Connection, OptionalExtension, TransactionBehavior};
use std::collections::HashMap;
use std::path::Path;
use std::time::Duration;

/// How long a writer waits for another's lock before giving up.
pub const BUSY_TIMEOUT: Duration = Duration::from_secs(120);

/// A SQLite records file.
pub struct SqliteStore {
    conn: Connection,
    name: String,
}

impl SqliteStore {
    /// Open (or create) the file.
    ///
    /// # Errors
    /// The file cannot be opened or is not a SQLite database (I/O).
    pub fn open(path: &Path) -> Result<SqliteStore> {
        let name = path.display().to_string();
        let conn = Connection::open(path).map_err(|e| db_error(&name, "cannot open", e))?;
        conn.busy_timeout(BUSY_TIMEOUT)
            .map_err(|e| db_error(&name, "busy timeout", e))?;
        // WAL: set once per file, kept by the file. Switching takes the
        // write lock, which the busy timeout waits for.
        let mode: String = conn
            .query_row("PRAGMA journal_mode = WAL", [], |r| r.get(0))
            .map_err(|e| db_error(&name, "cannot set WAL journal mode", e))?;
        if !mode.eq_ignore_ascii_case("wal") {
            return Err(db_error(
                &name,
                "journal mode",
                format!("WAL refused ({mode})"),
            ));
        }
        conn.execute_batch("PRAGMA foreign_keys = ON; PRAGMA synchronous = NORMAL;")
            .map_err(|e| db_error(&name, "pragmas", e))?;
        Ok(SqliteStore { conn, name })
    }

    fn err(&self, what: &str, e: impl std::fmt::Display) -> Error {
        db_error(&self.name, what, e)
    }
}

fn where_clause(f: &Filter) -> (String, Vec<rusqlite::types::Value>) {
    use rusqlite::types::Value;
    let mut c = Vec::new();
    let mut v: Vec<Value> = Vec::new();
    if let Some(s) = &f.serial {
        v.push(Value::Text(s.clone()));
        c.push(format!("serial = ?{}", v.len()));
    }
    if let Some(l) = &f.lot {
        v.push(Value::Text(l.clone()));
        c.push(format!("lot = ?{}", v.len()));
    }
    if let Some(cmd) = &f.command {
        v.push(Value::Text(cmd.clone()));
        c.push(format!("command = ?{}", v.len()));
    }
    if let Some(t) = f.since_unix_s {
        v.push(Value::Real(t));
        c.push(format!(
            "COALESCE(taken_at_unix_s, recorded_at_unix_s) >= ?{}",
            v.len()
        ));
    }
    let w = if c.is_empty() {
        String::new()
    } else {
        format!("WHERE {}", c.join(" AND "))
    };
    (w, v)
}

impl Store for SqliteStore {
    fn backend(&self) -> &'static str {
        "sqlite"
    }

    fn migrate(&mut self) -> Result<Migrated> {
        let name = self.name.clone();
        let e = |what: &str, x: rusqlite::Error| db_error(&name, what, x);
        let tx = self
            .conn
            .transaction_with_behavior(TransactionBehavior::Immediate)
            .map_err(|x| e("cannot begin the migration", x))?;
        tx.execute_batch(SCHEMA_TABLE)
            .map_err(|x| e("cannot create the schema table", x))?;
        let from: u32 = tx
            .query_row(
                "SELECT COALESCE(MAX(version), 0) FROM strapcal_schema",
                [],
                |r| r.get(0),
            )
            .map_err(|x| e("cannot read the schema version", x))?;
        check_not_newer(from, &name)?;
        let mut applied = Vec::new();
        for m in MIGRATIONS.iter().filter(|m| m.version > from) {
            tx.execute_batch(m.sqlite)
                .map_err(|x| e(&format!("migration {}", m.version), x))?;
            tx.execute(
                "INSERT INTO strapcal_schema (version, description, applied_at) VALUES (?1, ?2, ?3)",
                params![m.version, m.description, Timestamp::format_utc(now_unix_s())],
            )
            .map_err(|x| e("cannot record the migration", x))?;
            applied.push(format!("{}: {}", m.version, m.description));
        }
        tx.commit()
            .map_err(|x| e("cannot commit the migration", x))?;
        Ok(Migrated {
            backend: "sqlite",
            from_version: from,
            to_version: from.max(MIGRATIONS.last().map_or(0, |m| m.version)),
            applied,
        })
    }

    fn insert(&mut self, r: &NewRecord) -> Result<Inserted> {
        let name = self.name.clone();
        let e = |what: &str, x: rusqlite::Error| db_error(&name, what, x);
        let tx = self
            .conn
            .transaction_with_behavior(TransactionBehavior::Immediate)
            .map_err(|x| e("cannot begin the record", x))?;
        let now = now_unix_s();
        let id: Option<i64> = tx
            .query_row(
                "INSERT INTO runs (command, command_key, fingerprint, serial, model, lot, imu, \
                 procedure, fixture, calibration_model, taken_at, taken_at_unix_s, temperature_c, \
                 operator, station, strapcal_version, strapcal_commit, command_line, verdict, \
                 n_parameters, recorded_at, recorded_at_unix_s, document) VALUES (?1, ?2, ?3, ?4, \
                 ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?13, ?14, ?15, ?16, ?17, ?18, ?19, ?20, ?21, \
                 ?22, ?23) ON CONFLICT (fingerprint, command_key) DO NOTHING RETURNING id",
                params![
                    r.command,
                    r.command_key,
                    r.fingerprint,
                    r.serial,
                    r.model,
                    r.lot,
                    r.imu,
                    r.procedure,
                    r.fixture,
                    r.calibration_model,
                    r.taken_at,
                    r.taken_at_unix_s,
                    r.temperature_c,
                    r.operator,
                    r.station,
                    r.strapcal_version,
                    r.strapcal_commit,
                    r.command_line,
                    r.verdict,
                    r.parameters.len() as i64,
                    Timestamp::format_utc(now),
                    now,
                    r.document,
                ],
                |row| row.get(0),
            )
            .optional()
            .map_err(|x| e("cannot insert the run", x))?;
        let Some(id) = id else {
            let existing: i64 = tx
                .query_row(
                    "SELECT id FROM runs WHERE fingerprint = ?1 AND command_key = ?2",
                    params![r.fingerprint, r.command_key],
                    |row| row.get(0),
                )
                .map_err(|x| e("cannot find the existing run", x))?;
            tx.commit()
                .map_err(|x| e("cannot end the transaction", x))?;
            return Ok(Inserted::Existing(existing));
        };
        {
            let mut p = tx
                .prepare(
                    "INSERT INTO parameters (run_id, position, name, unit, value, sigma, \
                     observable, held_at_prior) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8)",
                )
                .map_err(|x| e("cannot prepare the parameters", x))?;
            for (i, q) in r.parameters.iter().enumerate() {
                p.execute(params![
                    id,
                    i as i64,
                    q.name,
                    q.unit,
                    q.value,
                    q.sigma,
                    q.observable,
                    q.held_at_prior
                ])
                .map_err(|x| e("cannot insert a parameter", x))?;
            }
            let mut f = tx
                .prepare(
                    "INSERT INTO figures (run_id, position, name, value, unit) \
                     VALUES (?1, ?2, ?3, ?4, ?5)",
                )
                .map_err(|x| e("cannot prepare the figures", x))?;
            for (i, q) in r.figures.iter().enumerate() {
                f.execute(params![id, i as i64, q.name, q.value, q.unit])
                    .map_err(|x| e("cannot insert a figure", x))?;
            }
        }
        tx.commit().map_err(|x| e("cannot commit the record", x))?;
        Ok(Inserted::New(id))
    }

    fn find(&mut self, fingerprint: &str, command_key: &str) -> Result<Option<i64>> {
        self.conn
            .query_row(
                "SELECT id FROM runs WHERE fingerprint = ?1 AND command_key = ?2",
                params![fingerprint, command_key],
                |row| row.get(0),
            )
            .optional()
            .map_err(|x| self.err("cannot look up the run", x))
    }

    fn list(&mut self, f: &Filter) -> Result<Vec<Record>> {
        let (w, v) = where_clause(f);
        // One read transaction: the runs and their rows from one snapshot.
        let tx = self
            .conn
            .transaction()
            .map_err(|x| db_error(&self.name, "cannot begin the listing", x))?;
        let name = self.name.clone();
        let e = |what: &str, x: rusqlite::Error| db_error(&name, what, x);
        let mut records = Vec::new();
        {
            let mut st = tx
                .prepare(&format!("SELECT {RUN_COLUMNS} FROM runs {w} {ORDER}"))
                .map_err(|x| e("cannot list the runs", x))?;
            let rows = st
                .query_map(params_from_iter(v.iter()), |row| {
                    Ok(Record {
                        id: row.get(0)?,
                        recorded_at: row.get(1)?,
                        recorded_at_unix_s: row.get(2)?,
                        run: NewRecordSummary {
                            command: row.get(3)?,
                            command_key: row.get(4)?,
                            fingerprint: row.get(5)?,
                            serial: row.get(6)?,
                            model: row.get(7)?,
                            lot: row.get(8)?,
                            imu: row.get(9)?,
                            procedure: row.get(10)?,
                            fixture: row.get(11)?,
                            calibration_model: row.get(12)?,
                            taken_at: row.get(13)?,
                            taken_at_unix_s: row.get(14)?,
                            temperature_c: row.get(15)?,
                            operator: row.get(16)?,
                            station: row.get(17)?,
                            strapcal_version: row.get(18)?,
                            strapcal_commit: row.get(19)?,
                            command_line: row.get(20)?,
                            verdict: row.get(21)?,
                            n_parameters: row.get::<_, i64>(22)? as usize,
                            parameters: Vec::new(),
                            figures: Vec::new(),
                        },
                    })
                })
                .map_err(|x| e("cannot list the runs", x))?;
            for r in rows {
                records.push(r.map_err(|x| e("cannot read a run", x))?);
            }
            let mut params_of: HashMap<i64, Vec<RecordParameter>> = HashMap::new();
            let mut st = tx
                .prepare(&format!(
                    "SELECT run_id, name, unit, value, sigma, observable, held_at_prior FROM parameters \
                     WHERE run_id IN (SELECT id FROM runs {w}) ORDER BY run_id, position"
                ))
                .map_err(|x| e("cannot list the parameters", x))?;
            let rows = st
                .query_map(params_from_iter(v.iter()), |row| {
                    Ok((
                        row.get::<_, i64>(0)?,
                        RecordParameter {
                            name: row.get(1)?,
                            unit: row.get(2)?,
                            value: row.get(3)?,
                            sigma: row.get(4)?,
                            observable: row.get(5)?,
                            held_at_prior: row.get(6)?,
                        },
                    ))
                })
                .map_err(|x| e("cannot list the parameters", x))?;
            for r in rows {
                let (id, p) = r.map_err(|x| e("cannot read a parameter", x))?;
                params_of.entry(id).or_default().push(p);
            }
            let mut figs_of: HashMap<i64, Vec<RecordFigure>> = HashMap::new();
            let mut st = tx
                .prepare(&format!(
                    "SELECT run_id, name, value, unit FROM figures \
                     WHERE run_id IN (SELECT id FROM runs {w}) ORDER BY run_id, position"
                ))
                .map_err(|x| e("cannot list the figures", x))?;
            let rows = st
                .query_map(params_from_iter(v.iter()), |row| {
                    Ok((
                        row.get::<_, i64>(0)?,
                        RecordFigure {
                            name: row.get(1)?,
                            value: row.get(2)?,
                            unit: row.get(3)?,
                        },
                    ))
                })
                .map_err(|x| e("cannot list the figures", x))?;
            for r in rows {
                let (id, f) = r.map_err(|x| e("cannot read a figure", x))?;
                figs_of.entry(id).or_default().push(f);
            }
            for r in &mut records {
                r.run.parameters = params_of.remove(&r.id).unwrap_or_default();
                r.run.figures = figs_of.remove(&r.id).unwrap_or_default();
            }
        }
        tx.commit().map_err(|x| e("cannot end the listing", x))?;
        Ok(records)
    }

    fn document(&mut self, id: i64) -> Result<Option<String>> {
        self.conn
            .query_row(
                "SELECT document FROM runs WHERE id = ?1",
                params![id],
                |r| r.get(0),
            )
            .optional()
            .map_err(|x| self.err("cannot read the document", x))
    }
}

/// A schema newer than this build is refused (its columns may mean other
/// things).
pub(crate) fn check_not_newer(version: u32, name: &str) -> Result<()> {
    let current = super::schema::CURRENT_VERSION;
    if version > current {
        return Err(Error::input(
            Location::file(name),
            format!(
                "records schema version {version} is newer than this strapcal understands ({current}); upgrade strapcal"
            ),
        ));
    }
    Ok(())
}

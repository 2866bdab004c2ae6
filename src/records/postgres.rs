//! The PostgreSQL backend (the synchronous `postgres` client, no TLS: a
//! lab server on its own network or a Unix socket). Every write is one
//! transaction; a migration holds an advisory transaction lock so that
//! shard processes starting together migrate once; the unique key
//! (fingerprint, command key) with `ON CONFLICT DO NOTHING` makes a
//! concurrent second recording of the same run a no-op.

use super::schema::{MIGRATIONS, ORDER, RUN_COLUMNS, SCHEMA_TABLE};
use super::sqlite::check_not_newer;
use super::{
    db_error, now_unix_s, redact, Filter, Inserted, Migrated, NewRecord, NewRecordSummary, Record,
    RecordFigure, RecordParameter, Store,
};
use crate::dataset::conditions::Timestamp;
use crate::error::Result;
use postgres::types::ToSql;
use postgres::{Client, NoTls};
use std::collections::HashMap;

/// Key of the advisory lock the migrations hold ("strapcal" in ASCII).
const MIGRATION_LOCK: i64 = 0x7374_7261_7063_616c;

/// A PostgreSQL records database.
pub struct PostgresStore {
    client: Client,
    name: String,
}

impl PostgresStore {
    /// Connect to `url` (`postgres://user:password@host:port/db`, or
    /// `postgres:///db?host=/run/postgresql` for a socket).
    ///
    /// # Errors
    /// The server cannot be reached or refuses the login (I/O).
    pub fn connect(url: &str) -> Result<PostgresStore> {
        let name = redact(url);
        let client =
            Client::connect(url, NoTls).map_err(|e| db_error(&name, "cannot connect", e))?;
        Ok(PostgresStore { client, name })
    }
}

type Params = Vec<Box<dyn ToSql + Sync>>;

fn where_clause(f: &Filter) -> (String, Params) {
    let mut c = Vec::new();
    let mut v: Params = Vec::new();
    if let Some(s) = &f.serial {
        v.push(Box::new(s.clone()));
        c.push(format!("serial = ${}", v.len()));
    }
    if let Some(l) = &f.lot {
        v.push(Box::new(l.clone()));
        c.push(format!("lot = ${}", v.len()));
    }
    if let Some(cmd) = &f.command {
        v.push(Box::new(cmd.clone()));
        c.push(format!("command = ${}", v.len()));
    }
    if let Some(t) = f.since_unix_s {
        v.push(Box::new(t));
        c.push(format!(
            "COALESCE(taken_at_unix_s, recorded_at_unix_s::DOUBLE PRECISION) >= ${}",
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

fn refs(p: &Params) -> Vec<&(dyn ToSql + Sync)> {
    p.iter().map(|b| b.as_ref()).collect()
}

impl Store for PostgresStore {
    fn backend(&self) -> &'static str {
        "postgresql"
    }

    fn migrate(&mut self) -> Result<Migrated> {
        let name = self.name.clone();
        let e = |what: &str, x: postgres::Error| db_error(&name, what, x);
        let mut tx = self
            .client
            .transaction()
            .map_err(|x| e("cannot begin the migration", x))?;
        tx.execute("SELECT pg_advisory_xact_lock($1)", &[&MIGRATION_LOCK])
            .map_err(|x| e("cannot lock the migration", x))?;
        tx.batch_execute(SCHEMA_TABLE)
            .map_err(|x| e("cannot create the schema table", x))?;
        let from: i32 = tx
            .query_one("SELECT COALESCE(MAX(version), 0) FROM strapcal_schema", &[])
            .map_err(|x| e("cannot read the schema version", x))?
            .get(0);
        let from = from.max(0) as u32;
        check_not_newer(from, &name)?;
        let mut applied = Vec::new();
        for m in MIGRATIONS.iter().filter(|m| m.version > from) {
            tx.batch_execute(m.postgres)
                .map_err(|x| e(&format!("migration {}", m.version), x))?;
            tx.execute(
                "INSERT INTO strapcal_schema (version, description, applied_at) VALUES ($1, $2, $3)",
                &[
                    &(m.version as i32),
                    &m.description,
                    &Timestamp::format_utc(now_unix_s()),
                ],
            )
            .map_err(|x| e("cannot record the migration", x))?;
            applied.push(format!("{}: {}", m.version, m.description));
        }
        tx.commit()
            .map_err(|x| e("cannot commit the migration", x))?;
        Ok(Migrated {
            backend: "postgresql",
            from_version: from,
            to_version: from.max(MIGRATIONS.last().map_or(0, |m| m.version)),
            applied,
        })
    }

    fn insert(&mut self, r: &NewRecord) -> Result<Inserted> {
        let name = self.name.clone();
        let e = |what: &str, x: postgres::Error| db_error(&name, what, x);
        let mut tx = self
            .client
            .transaction()
            .map_err(|x| e("cannot begin the record", x))?;
        let now = now_unix_s();
        let n = r.parameters.len() as i64;
        let at = Timestamp::format_utc(now);
        let row = tx
            .query_opt(
                "INSERT INTO runs (command, command_key, fingerprint, serial, model, lot, imu, \
                 procedure, fixture, calibration_model, taken_at, taken_at_unix_s, temperature_c, \
                 operator, station, strapcal_version, strapcal_commit, command_line, verdict, \
                 n_parameters, recorded_at, recorded_at_unix_s, document) VALUES ($1, $2, $3, $4, \
                 $5, $6, $7, $8, $9, $10, $11, $12, $13, $14, $15, $16, $17, $18, $19, $20, $21, \
                 $22, $23) ON CONFLICT (fingerprint, command_key) DO NOTHING RETURNING id",
                &[
                    &r.command,
                    &r.command_key,
                    &r.fingerprint,
                    &r.serial,
                    &r.model,
                    &r.lot,
                    &r.imu,
                    &r.procedure,
                    &r.fixture,
                    &r.calibration_model,
                    &r.taken_at,
                    &r.taken_at_unix_s,
                    &r.temperature_c,
                    &r.operator,
                    &r.station,
                    &r.strapcal_version,
                    &r.strapcal_commit,
                    &r.command_line,
                    &r.verdict,
                    &n,
                    &at,
                    &now,
                    &r.document,
                ],
            )
            .map_err(|x| e("cannot insert the run", x))?;
        let Some(row) = row else {
            let existing: i64 = tx
                .query_one(
                    "SELECT id FROM runs WHERE fingerprint = $1 AND command_key = $2",
                    &[&r.fingerprint, &r.command_key],
                )
                .map_err(|x| e("cannot find the existing run", x))?
                .get(0);
            tx.commit()
                .map_err(|x| e("cannot end the transaction", x))?;
            return Ok(Inserted::Existing(existing));
        };
        let id: i64 = row.get(0);
        let p = tx
            .prepare(
                "INSERT INTO parameters (run_id, position, name, unit, value, sigma, observable, \
                 held_at_prior) VALUES ($1, $2, $3, $4, $5, $6, $7, $8)",
            )
            .map_err(|x| e("cannot prepare the parameters", x))?;
        for (i, q) in r.parameters.iter().enumerate() {
            tx.execute(
                &p,
                &[
                    &id,
                    &(i as i64),
                    &q.name,
                    &q.unit,
                    &q.value,
                    &q.sigma,
                    &q.observable,
                    &q.held_at_prior,
                ],
            )
            .map_err(|x| e("cannot insert a parameter", x))?;
        }
        let f = tx
            .prepare(
                "INSERT INTO figures (run_id, position, name, value, unit) VALUES ($1, $2, $3, $4, $5)",
            )
            .map_err(|x| e("cannot prepare the figures", x))?;
        for (i, q) in r.figures.iter().enumerate() {
            tx.execute(&f, &[&id, &(i as i64), &q.name, &q.value, &q.unit])
                .map_err(|x| e("cannot insert a figure", x))?;
        }
        tx.commit().map_err(|x| e("cannot commit the record", x))?;
        Ok(Inserted::New(id))
    }

    fn find(&mut self, fingerprint: &str, command_key: &str) -> Result<Option<i64>> {
        let name = self.name.clone();
        Ok(self
            .client
            .query_opt(
                "SELECT id FROM runs WHERE fingerprint = $1 AND command_key = $2",
                &[&fingerprint, &command_key],
            )
            .map_err(|x| db_error(&name, "cannot look up the run", x))?
            .map(|r| r.get(0)))
    }

    fn list(&mut self, f: &Filter) -> Result<Vec<Record>> {
        let name = self.name.clone();
        let e = |what: &str, x: postgres::Error| db_error(&name, what, x);
        let (w, v) = where_clause(f);
        let v = refs(&v);
        // One snapshot for the runs and their rows.
        let mut tx = self
            .client
            .build_transaction()
            .isolation_level(postgres::IsolationLevel::RepeatableRead)
            .read_only(true)
            .start()
            .map_err(|x| e("cannot begin the listing", x))?;
        let rows = tx
            .query(&format!("SELECT {RUN_COLUMNS} FROM runs {w} {ORDER}"), &v)
            .map_err(|x| e("cannot list the runs", x))?;
        let mut records: Vec<Record> = rows
            .iter()
            .map(|row| Record {
                id: row.get(0),
                recorded_at: row.get(1),
                recorded_at_unix_s: row.get(2),
                run: NewRecordSummary {
                    command: row.get(3),
                    command_key: row.get(4),
                    fingerprint: row.get(5),
                    serial: row.get(6),
                    model: row.get(7),
                    lot: row.get(8),
                    imu: row.get(9),
                    procedure: row.get(10),
                    fixture: row.get(11),
                    calibration_model: row.get(12),
                    taken_at: row.get(13),
                    taken_at_unix_s: row.get(14),
                    temperature_c: row.get(15),
                    operator: row.get(16),
                    station: row.get(17),
                    strapcal_version: row.get(18),
                    strapcal_commit: row.get(19),
                    command_line: row.get(20),
                    verdict: row.get(21),
                    n_parameters: row.get::<_, i64>(22).max(0) as usize,
                    parameters: Vec::new(),
                    figures: Vec::new(),
                },
            })
            .collect();
        let mut params_of: HashMap<i64, Vec<RecordParameter>> = HashMap::new();
        for row in tx
            .query(
                &format!(
                    "SELECT run_id, name, unit, value, sigma, observable, held_at_prior FROM parameters \
                     WHERE run_id IN (SELECT id FROM runs {w}) ORDER BY run_id, position"
                ),
                &v,
            )
            .map_err(|x| e("cannot list the parameters", x))?
        {
            params_of
                .entry(row.get(0))
                .or_default()
                .push(RecordParameter {
                    name: row.get(1),
                    unit: row.get(2),
                    value: row.get(3),
                    sigma: row.get(4),
                    observable: row.get(5),
                    held_at_prior: row.get(6),
                });
        }
        let mut figs_of: HashMap<i64, Vec<RecordFigure>> = HashMap::new();
        for row in tx
            .query(
                &format!(
                    "SELECT run_id, name, value, unit FROM figures \
                     WHERE run_id IN (SELECT id FROM runs {w}) ORDER BY run_id, position"
                ),
                &v,
            )
            .map_err(|x| e("cannot list the figures", x))?
        {
            figs_of.entry(row.get(0)).or_default().push(RecordFigure {
                name: row.get(1),
                value: row.get(2),
                unit: row.get(3),
            });
        }
        tx.commit().map_err(|x| e("cannot end the listing", x))?;
        for r in &mut records {
            r.run.parameters = params_of.remove(&r.id).unwrap_or_default();
            r.run.figures = figs_of.remove(&r.id).unwrap_or_default();
        }
        Ok(records)
    }

    fn document(&mut self, id: i64) -> Result<Option<String>> {
        let name = self.name.clone();
        Ok(self
            .client
            .query_opt("SELECT document FROM runs WHERE id = $1", &[&id])
            .map_err(|x| db_error(&name, "cannot read the document", x))?
            .map(|r| r.get(0)))
    }
}

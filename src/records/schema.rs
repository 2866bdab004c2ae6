//! The records schema and its versioned migrations, one SQL text per
//! backend for each version. A database holds the versions applied in
//! `strapcal_schema`; [`crate::records::Store::migrate`] applies the
//! missing ones in order, inside one transaction that concurrent callers
//! serialise on (SQLite: `BEGIN IMMEDIATE`; PostgreSQL: an advisory
//! transaction lock). Documented in `docs/records.md`.

/// One schema version.
#[derive(Debug, Clone, Copy)]
pub struct Migration {
    /// Version number (1, 2, …).
    pub version: u32,
    /// What it changes.
    pub description: &'static str,
    /// SQLite statements.
    pub sqlite: &'static str,
    /// PostgreSQL statements.
    pub postgres: &'static str,
}

/// The schema version this build writes.
pub const CURRENT_VERSION: u32 = 1;

/// The bookkeeping table (the same text for both backends).
pub const SCHEMA_TABLE: &str = "CREATE TABLE IF NOT EXISTS strapcal_schema (
    version INTEGER PRIMARY KEY,
    description TEXT NOT NULL,
    applied_at TEXT NOT NULL
)";

/// Every migration, in order.
pub const MIGRATIONS: &[Migration] = &[Migration {
    version: 1,
    description: "runs, parameters and figures",
    sqlite: "
CREATE TABLE runs (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    command TEXT NOT NULL,
    command_key TEXT NOT NULL,
    fingerprint TEXT NOT NULL,
    serial TEXT,
    model TEXT,
    lot TEXT,
    imu TEXT NOT NULL,
    procedure TEXT NOT NULL,
    fixture TEXT,
    calibration_model TEXT,
    taken_at TEXT,
    taken_at_unix_s REAL,
    temperature_c REAL,
    operator TEXT,
    station TEXT,
    strapcal_version TEXT NOT NULL,
    strapcal_commit TEXT NOT NULL,
    command_line TEXT NOT NULL,
    verdict TEXT,
    n_parameters INTEGER NOT NULL,
    recorded_at TEXT NOT NULL,
    recorded_at_unix_s INTEGER NOT NULL,
    document TEXT NOT NULL,
    UNIQUE (fingerprint, command_key)
);
CREATE INDEX runs_serial ON runs (serial);
CREATE INDEX runs_lot ON runs (lot);
CREATE TABLE parameters (
    run_id INTEGER NOT NULL REFERENCES runs (id) ON DELETE CASCADE,
    position INTEGER NOT NULL,
    name TEXT NOT NULL,
    unit TEXT NOT NULL,
    value REAL NOT NULL,
    sigma REAL,
    observable INTEGER NOT NULL,
    held_at_prior INTEGER NOT NULL,
    PRIMARY KEY (run_id, position)
);
CREATE TABLE figures (
    run_id INTEGER NOT NULL REFERENCES runs (id) ON DELETE CASCADE,
    position INTEGER NOT NULL,
    name TEXT NOT NULL,
    value REAL NOT NULL,
    unit TEXT NOT NULL,
    PRIMARY KEY (run_id, position)
);
",
    postgres: "
CREATE TABLE runs (
    id BIGSERIAL PRIMARY KEY,
    command TEXT NOT NULL,
    command_key TEXT NOT NULL,
    fingerprint TEXT NOT NULL,
    serial TEXT,
    model TEXT,
    lot TEXT,
    imu TEXT NOT NULL,
    procedure TEXT NOT NULL,
    fixture TEXT,
    calibration_model TEXT,
    taken_at TEXT,
    taken_at_unix_s DOUBLE PRECISION,
    temperature_c DOUBLE PRECISION,
    operator TEXT,
    station TEXT,
    strapcal_version TEXT NOT NULL,
    strapcal_commit TEXT NOT NULL,
    command_line TEXT NOT NULL,
    verdict TEXT,
    n_parameters BIGINT NOT NULL,
    recorded_at TEXT NOT NULL,
    recorded_at_unix_s BIGINT NOT NULL,
    document TEXT NOT NULL,
    UNIQUE (fingerprint, command_key)
);
CREATE INDEX runs_serial ON runs (serial);
CREATE INDEX runs_lot ON runs (lot);
CREATE TABLE parameters (
    run_id BIGINT NOT NULL REFERENCES runs (id) ON DELETE CASCADE,
    position BIGINT NOT NULL,
    name TEXT NOT NULL,
    unit TEXT NOT NULL,
    value DOUBLE PRECISION NOT NULL,
    sigma DOUBLE PRECISION,
    observable BOOLEAN NOT NULL,
    held_at_prior BOOLEAN NOT NULL,
    PRIMARY KEY (run_id, position)
);
CREATE TABLE figures (
    run_id BIGINT NOT NULL REFERENCES runs (id) ON DELETE CASCADE,
    position BIGINT NOT NULL,
    name TEXT NOT NULL,
    value DOUBLE PRECISION NOT NULL,
    unit TEXT NOT NULL,
    PRIMARY KEY (run_id, position)
);
",
}];

/// The columns of `runs` a listing reads, in the order both backends'
/// row readers expect.
pub const RUN_COLUMNS: &str = "id, recorded_at, recorded_at_unix_s, command, command_key, \
    fingerprint, serial, model, lot, imu, procedure, fixture, calibration_model, taken_at, \
    taken_at_unix_s, temperature_c, operator, station, strapcal_version, strapcal_commit, \
    command_line, verdict, n_parameters";

/// The `ORDER BY` of a listing: data taken, else recorded; then id.
pub const ORDER: &str = "ORDER BY COALESCE(taken_at_unix_s, recorded_at_unix_s), id";

#[cfg(test)]
mod tests {
    #[test]
    fn versions_are_consecutive() {
        for (i, m) in super::MIGRATIONS.iter().enumerate() {
            assert_eq!(m.version as usize, i + 1);
        }
        assert_eq!(
            super::MIGRATIONS.last().unwrap().version,
            super::CURRENT_VERSION
        );
    }
}

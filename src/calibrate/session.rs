//! A calibration session: the dataset(s) a fit is made from and the site
//! it assumes. Several sessions of one IMU at one site on one table set-up
//! are joined into one ([`combine_sessions`]) so that one set of sensor
//! errors and table nuisance angles is fitted to all of them.
//!
//! Units: latitude in degrees at this interface (the caller's option),
//! radians inside [`Site`].

use crate::dataset::Dataset;
use crate::error::{Error, Location, Result};
use crate::geo::earth::{normal_gravity_m_s2, Site};
use crate::latitude::estimate::{estimate, Estimator, Gravity, LatitudeOptions};

/// The site of a dataset with the latitude the command needs: the
/// manifest's, the caller's `latitude_deg` (degrees), or (latitude free) a first estimate from
/// the static positions.
pub fn site_for(ds: &Dataset, latitude_deg: Option<f64>, need_known: bool) -> Result<Site> {
    let mut site = ds.site;
    if let Some(deg) = latitude_deg {
        site.latitude_rad = crate::geo::latitude::Latitude::from_deg(deg)
            .map_err(|m| Error::input(Location::argument("latitude_deg"), m))?
            .rad();
        if ds.manifest.site.gravity_m_s2.is_none() {
            site.gravity_m_s2 = normal_gravity_m_s2(site.latitude_rad, site.height_m);
        }
        return Ok(site);
    }
    if ds.reference_latitude_rad.is_some() {
        return Ok(site);
    }
    if !ds.gyro_present {
        // Accelerometer only: the latitude plays no part (gravity is the
        // manifest's, else standard gravity).
        return Ok(site);
    }
    if need_known {
        return Err(Error::input(
            Location::file(&ds.manifest_path).with_field("site.latitude"),
            "the dataset gives no site latitude: add it to dataset.toml, give it (option latitude_deg), or fit it (latitude free)",
        ));
    }
    // Latitude free without a reference: start from the static positions.
    let opts = LatitudeOptions {
        estimator: Estimator::Normalized,
        gravity: Gravity::Fixed(site.gravity_m_s2),
        ..LatitudeOptions::default()
    };
    let lats: Vec<f64> = ds
        .procedure
        .steps
        .iter()
        .zip(ds.steps.iter())
        .filter(|(s, _)| s.is_static())
        .filter_map(|(_, r)| estimate(&r.average.omega_rad_s, &r.average.f_m_s2, &opts).ok())
        .map(|e| e.latitude_rad)
        .collect();
    if !lats.is_empty() {
        site.latitude_rad = lats.iter().sum::<f64>() / lats.len() as f64;
    }
    Ok(site)
}

/// Join several sessions into one for a joint fit: steps concatenated in
/// the order given, labels prefixed with the session's procedure name when
/// there is more than one session, fingerprints joined with `+`. The
/// sessions must be of the same IMU (manifest `imu`) at the same site
/// (latitude, height, gravity); the fit then shares one set of sensor
/// errors and table nuisance angles between them.
pub fn combine_sessions(mut sessions: Vec<Dataset>) -> Result<Dataset> {
    // The table fixture needs each position's declared face: refuse free
    // positions before anything else is asked of the session.
    for ds in &sessions {
        if !ds.procedure.declares_faces() {
            return Err(Error::input(
                Location::file(&ds.manifest_path).with_field("procedure"),
                format!(
                    "procedure '{}' has free positions without declared faces: the table fixture needs declared faces (a procedure with a face per step); calibrate such a session with the free fixture",
                    ds.procedure.name
                ),
            ));
        }
    }
    if sessions.len() == 1 {
        return Ok(sessions.remove(0));
    }
    let mut first = sessions.remove(0);
    let prefix = |name: &str, label: &str| format!("{name}/{label}");
    let name0 = first.procedure.name.clone();
    for st in first.procedure.steps.iter_mut() {
        relabel(st, &prefix(&name0, st.label()));
    }
    for r in first.steps.iter_mut() {
        r.average.label = prefix(&name0, &r.average.label);
    }
    let mut names = vec![name0];
    let mut prints = vec![first.fingerprint.clone()];
    for ds in sessions {
        let loc = Location::file(&ds.manifest_path);
        if ds.manifest.imu != first.manifest.imu {
            return Err(Error::input(
                loc.with_field("imu"),
                format!(
                    "IMU '{}' differs from '{}' of the first session: a joint fit needs one IMU",
                    ds.manifest.imu, first.manifest.imu
                ),
            ));
        }
        let (a, b) = (ds.site, first.site);
        if (a.latitude_rad - b.latitude_rad).abs() > 1e-9
            || (a.height_m - b.height_m).abs() > 1e-6
            || (a.gravity_m_s2 - b.gravity_m_s2).abs() > 1e-9
            || ds.reference_latitude_rad.is_some() != first.reference_latitude_rad.is_some()
        {
            return Err(Error::input(
                loc.with_field("site"),
                "site (latitude, height, gravity) differs from the first session's: a joint fit needs one site",
            ));
        }
        let name = ds.procedure.name.clone();
        if ds.gyro_present != first.gyro_present {
            return Err(Error::input(
                loc.with_field("gyro.absent"),
                format!(
                    "session '{name}' {} a gyro and the first session {}: fit accelerometer-only sessions on their own",
                    if ds.gyro_present { "has" } else { "has no" },
                    if first.gyro_present { "has one" } else { "has none" }
                ),
            ));
        }
        if names.contains(&name) {
            return Err(Error::input(
                loc.with_field("procedure.name"),
                format!("procedure '{name}' appears twice: give each session once"),
            ));
        }
        for mut st in ds.procedure.steps {
            let l = prefix(&name, st.label());
            relabel(&mut st, &l);
            first.procedure.steps.push(st);
        }
        for mut r in ds.steps {
            r.average.label = prefix(&name, &r.average.label);
            first.steps.push(r);
        }
        first.warnings.extend(ds.warnings);
        names.push(name);
        prints.push(ds.fingerprint);
    }
    first.procedure.name = names.join("+");
    first.procedure.description = format!("joint fit of {} sessions", names.len());
    first.fingerprint = prints.join("+");
    Ok(first)
}

fn relabel(st: &mut crate::dataset::procedure::Step, new: &str) {
    use crate::dataset::procedure::Step;
    match st {
        Step::Static { label, .. } | Step::Rate { label, .. } | Step::Turn { label, .. } => {
            *label = new.to_string()
        }
    }
}

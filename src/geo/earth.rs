//! The Earth as seen by a strapdown IMU at rest: WGS-84 rotation rate,
//! Somigliana normal gravity, and the Earth-rate and specific-force vectors
//! in the local ENU navigation frame.
//!
//! Frame: ENU (x east, y north, z up), as in the source paper's `Oξηζ`.
//! Units: rad/s, m/s², radians, metres.
//!
//! An accelerometer at rest measures *specific force* `f = −g_vector`, so the
//! up axis reads `+γ`: `f_n = (0, 0, +γ)` (the paper's experimental data have
//! this sign, see `docs/method.md`).

use nalgebra::Vector3;

/// WGS-84 Earth rotation rate Ω, rad/s (NIMA TR8350.2, 2000).
pub const EARTH_RATE_RAD_S: f64 = 7.292115e-5;
/// WGS-84 semi-major axis a, m.
pub const WGS84_A_M: f64 = 6_378_137.0;
/// WGS-84 inverse flattening 1/f.
pub const WGS84_INV_F: f64 = 298.257223563;
/// Somigliana: normal gravity at the equator γ_e, m/s² (WGS-84).
pub const GAMMA_E_M_S2: f64 = 9.7803253359;
/// Somigliana: normal-gravity constant k (WGS-84).
pub const SOMIGLIANA_K: f64 = 0.00193185265241;
/// WGS-84 first eccentricity squared e².
pub const WGS84_E2: f64 = 0.00669437999013;
/// Free-air height correction of normal gravity, m/s² per metre (first
/// order; TR8350.2 eq. 4-3 gives −3.087691e-6 + a latitude term; the
/// method (`docs/method.md`) use −3.086e-6). This is the linear coefficient used here.
pub const FREE_AIR_GRADIENT_M_S2_PER_M: f64 = -3.086e-6;
/// The paper's nominal gravity, m/s² (used with `--gravity 9.81`).
pub const PAPER_GRAVITY_M_S2: f64 = 9.81;
/// Site heights a dataset may give, m: from the shore of the Dead Sea
/// (≈ −430 m) to above the highest summit (8 849 m), rounded out to
/// −500…10 000 m. Normal gravity stays within 9.75–9.84 m/s² over it.
pub const SITE_HEIGHT_RANGE_M: (f64, f64) = (-500.0, 10_000.0);
/// Gravity a dataset's `gravity_m_s2` override may give, m/s²: the
/// simulator's declared range (`simulate --gravity-m-s2`, every dataset it
/// writes must read back), which holds every terrestrial value
/// (9.76–9.84 m/s² at the surface, Moritz 2000, the GRS80 normal gravity).
pub const SITE_GRAVITY_RANGE_M_S2: (f64, f64) = (9.0, 10.5);

/// Somigliana normal gravity on the ellipsoid at geodetic latitude `lat_rad`,
/// plus the linear free-air correction for ellipsoidal height `height_m`.
///
/// # Formula
/// `γ(φ, h) = γ_e (1 + k sin²φ) / √(1 − e² sin²φ) + (−3.086e-6) h`
///
/// # Examples
/// ```
/// use strapcal::geo::earth::normal_gravity_m_s2;
/// // WGS-84 normal gravity: 9.7803253 at the equator, 9.8321849 at the pole.
/// assert!((normal_gravity_m_s2(0.0, 0.0) - 9.7803253359).abs() < 1e-9);
/// assert!((normal_gravity_m_s2(std::f64::consts::FRAC_PI_2, 0.0) - 9.8321849379).abs() < 1e-8);
/// ```
pub fn normal_gravity_m_s2(lat_rad: f64, height_m: f64) -> f64 {
    let s2 = lat_rad.sin().powi(2);
    GAMMA_E_M_S2 * (1.0 + SOMIGLIANA_K * s2) / (1.0 - WGS84_E2 * s2).sqrt()
        + FREE_AIR_GRADIENT_M_S2_PER_M * height_m
}

/// Earth-rate vector in ENU at latitude `lat_rad`: `Ω (0, cos φ, sin φ)`
/// (paper, Ω_geo in §1).
pub fn earth_rate_enu(lat_rad: f64) -> Vector3<f64> {
    Vector3::new(
        0.0,
        EARTH_RATE_RAD_S * lat_rad.cos(),
        EARTH_RATE_RAD_S * lat_rad.sin(),
    )
}

/// Specific force at rest in ENU: `(0, 0, +γ)`.
pub fn specific_force_enu(gravity_m_s2: f64) -> Vector3<f64> {
    Vector3::new(0.0, 0.0, gravity_m_s2)
}

/// A site on the Earth: latitude, height and the gravity magnitude used.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Site {
    /// Latitude, rad (astronomic latitude for an inertial measurement).
    pub latitude_rad: f64,
    /// Height above the ellipsoid, m.
    pub height_m: f64,
    /// Gravity magnitude γ, m/s².
    pub gravity_m_s2: f64,
}

impl Site {
    /// A site with Somigliana normal gravity at its latitude and height.
    pub fn with_normal_gravity(latitude_rad: f64, height_m: f64) -> Self {
        Site {
            latitude_rad,
            height_m,
            gravity_m_s2: normal_gravity_m_s2(latitude_rad, height_m),
        }
    }
    /// Earth rate in ENU at this site, rad/s.
    pub fn earth_rate_enu(&self) -> Vector3<f64> {
        earth_rate_enu(self.latitude_rad)
    }
    /// Specific force at rest in ENU at this site, m/s².
    pub fn specific_force_enu(&self) -> Vector3<f64> {
        specific_force_enu(self.gravity_m_s2)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn earth_rate_in_deg_h() {
        // 7.292115e-5 rad/s = 15.041067 deg/h (method (`docs/method.md`), Constants).
        let deg_h = EARTH_RATE_RAD_S.to_degrees() * 3600.0;
        assert!((deg_h - 15.041067).abs() < 5e-7);
    }

    #[test]
    fn gravity_at_kyiv() {
        // Somigliana at 50.45°, h = 0, independent evaluation (python:
        // 9.7803253359*(1+0.00193185265241*s2)/sqrt(1-0.00669437999013*s2)).
        let g = normal_gravity_m_s2(50.45f64.to_radians(), 0.0);
        assert!((g - 9.811103).abs() < 1e-6, "{g}");
        let g100 = normal_gravity_m_s2(50.45f64.to_radians(), 100.0);
        assert!((g - g100 - 3.086e-4).abs() < 1e-12);
    }
}

//! Files in and out: opening inputs with gzip recognised by its magic
//! bytes ([`open`]), the one number parser ([`number`]), the one number formatter
//! ([`number_format`]) and the one
//! delimited-text reader ([`text`]) of every text input, fixed-size binary
//! records ([`binary`]), ROS 1/ROS 2/MCAP recordings of `sensor_msgs/Imu`
//! ([`ros`]), content
//! fingerprints ([`fingerprint`]), TOML with one error rule ([`toml`]), atomic publication of outputs that never
//! overwrites an input ([`atomic`]) and JSON serialization that never
//! writes NaN ([`json`]). No domain knowledge lives here.

pub mod atomic;
pub mod binary;
pub mod fingerprint;
pub mod json;
pub mod number;
pub mod number_format;
pub mod open;
pub mod ros;
pub mod text;
pub mod toml;

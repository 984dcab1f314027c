//! The opening every reader of an input file shares (issue 9): a byte-order mark refused with a
//! message that says how to fix it, then the TOML parse. Below every module that reads a file
//! format (scene, sensors, profile, scenario families, vehicle, sweep and spec files).

/// The message for a text that starts with a UTF-8 byte-order mark (rejected in every file
/// format the tool reads, so that JSON and TOML behave alike).
pub fn byte_order_mark_problem(text: &str) -> Option<&'static str> {
    text.starts_with('\u{feff}')
        .then_some("starts with a UTF-8 byte-order mark (BOM); save it as UTF-8 without a BOM")
}

/// Parses a TOML file's text into `T`, refusing a byte-order mark first: the opening every TOML
/// reader shares (sweep, profile, spec, scenario family, sensor and vehicle files). The error is
/// the message to report against the file as a whole.
pub fn parse_toml<T: serde::de::DeserializeOwned>(text: &str) -> Result<T, String> {
    if let Some(problem) = byte_order_mark_problem(text) {
        return Err(problem.to_string());
    }
    toml::from_str(text).map_err(|e| e.to_string())
}

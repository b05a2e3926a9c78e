//! Verification cases against exact solutions (filled in below).
use crate::error::Result;
/// Entry point of `eulerbush verify`.
pub fn run_cli(_quick: bool, _out: &std::path::Path, _cases: &[String]) -> Result<()> {
    Ok(())
}

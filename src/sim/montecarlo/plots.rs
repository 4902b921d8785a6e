//! placeholder
use super::{Row, StudyConfig};
pub fn write_plots(_c: &StudyConfig, _r: &[Row], _d: &std::path::Path) -> anyhow::Result<()> { Ok(()) }

//! `demo` (placeholder until the demo cases land).
pub fn command(_raw: &[String]) -> anyhow::Result<i32> {
    anyhow::bail!("demo is not built yet")
}

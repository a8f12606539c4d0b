//! `bench` (placeholder until the benchmark lands).
pub fn command(_raw: &[String]) -> anyhow::Result<i32> {
    anyhow::bail!("bench is not built yet")
}

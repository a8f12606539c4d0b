//! A small command-line parser: `--flag value` options, `--switch` flags and
//! positional arguments, with errors that say what was expected.

use anyhow::{bail, Result};

pub struct Args {
    positional: Vec<String>,
    options: Vec<(String, Option<String>)>,
    used: Vec<bool>,
}

impl Args {
    /// `switches` are the options that take no value.
    pub fn parse(raw: &[String], switches: &[&str]) -> Result<Args> {
        let mut positional = Vec::new();
        let mut options = Vec::new();
        let mut it = raw.iter();
        while let Some(a) = it.next() {
            if let Some(name) = a.strip_prefix("--") {
                if switches.contains(&name) {
                    options.push((name.to_string(), None));
                } else {
                    let Some(v) = it.next() else {
                        bail!("--{name} needs a value");
                    };
                    options.push((name.to_string(), Some(v.clone())));
                }
            } else {
                positional.push(a.clone());
            }
        }
        let used = vec![false; options.len()];
        Ok(Args {
            positional,
            options,
            used,
        })
    }

    pub fn value(&mut self, name: &str) -> Option<String> {
        let i = self.options.iter().position(|(n, _)| n == name)?;
        self.used[i] = true;
        self.options[i].1.clone()
    }

    pub fn required(&mut self, name: &str) -> Result<String> {
        self.value(name)
            .ok_or_else(|| anyhow::anyhow!("--{name} is required"))
    }

    pub fn flag(&mut self, name: &str) -> bool {
        match self.options.iter().position(|(n, _)| n == name) {
            Some(i) => {
                self.used[i] = true;
                true
            }
            None => false,
        }
    }

    pub fn number(&mut self, name: &str) -> Result<Option<f64>> {
        match self.value(name) {
            None => Ok(None),
            Some(v) => match v.parse::<f64>() {
                Ok(x) if x.is_finite() => Ok(Some(x)),
                _ => bail!("--{name} expects a number, found '{v}'"),
            },
        }
    }

    pub fn positional(&self) -> &[String] {
        &self.positional
    }

    /// Fails on options nobody asked for (a typo must not be silently ignored).
    pub fn finish(&self) -> Result<()> {
        if let Some((n, _)) = self
            .options
            .iter()
            .zip(&self.used)
            .find(|(_, u)| !**u)
            .map(|(o, _)| o)
        {
            bail!("unknown option --{n}; see 'motion-analogies help'");
        }
        Ok(())
    }
}

/// Parses `START:END` in seconds.
pub fn time_range(s: &str) -> Result<(f64, f64)> {
    let (a, b) = s
        .split_once(':')
        .ok_or_else(|| anyhow::anyhow!("expected START:END in seconds, found '{s}'"))?;
    let (a, b): (f64, f64) = (a.trim().parse()?, b.trim().parse()?);
    if !(a.is_finite() && b.is_finite() && b > a && a >= 0.0) {
        bail!("expected 0 ≤ START < END, found '{s}'");
    }
    Ok((a, b))
}

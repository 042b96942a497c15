//! `foldmold devices` (being built; see the open issue).

/// Arguments of `foldmold devices`.
#[derive(clap::Args)]
pub struct Args {}

/// Runs `foldmold devices`.
pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("`foldmold devices` is not built yet")
}

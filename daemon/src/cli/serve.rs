//! `foldmold serve` (being built; see the open issue).

/// Arguments of `foldmold serve`.
#[derive(clap::Args)]
pub struct Args {}

/// Runs `foldmold serve`.
pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("`foldmold serve` is not built yet")
}

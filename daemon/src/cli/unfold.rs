//! `foldmold unfold` (being built; see the open issue).

/// Arguments of `foldmold unfold`.
#[derive(clap::Args)]
pub struct Args {}

/// Runs `foldmold unfold`.
pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("`foldmold unfold` is not built yet")
}

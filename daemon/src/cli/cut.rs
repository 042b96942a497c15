//! `foldmold cut` (being built; see the open issue).

/// Arguments of `foldmold cut`.
#[derive(clap::Args)]
pub struct Args {}

/// Runs `foldmold cut`.
pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("`foldmold cut` is not built yet")
}

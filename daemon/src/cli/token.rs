//! `foldmold token` (being built; see the open issue).

/// Token subcommands.
#[derive(clap::Subcommand)]
pub enum Command {
    /// Create a token.
    Create,
}

/// Runs `foldmold token`.
pub fn run(_cmd: Command) -> anyhow::Result<()> {
    anyhow::bail!("`foldmold token` is not built yet")
}

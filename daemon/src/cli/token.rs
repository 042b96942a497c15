//! `foldmold token`: make, list and revoke people's access tokens in the daemon's store.

use anyhow::Context;
use foldmold_daemon::model::Role;
use foldmold_daemon::store::StoreError;
use foldmold_daemon::Store;
use std::path::PathBuf;

/// Where the store is.
#[derive(clap::Args)]
pub struct StoreArgs {
    /// The daemon's data directory (default: from the configuration, else ./foldmold-data).
    #[arg(long, value_name = "DIR")]
    pub data_dir: Option<PathBuf>,
    /// The daemon's configuration file.
    #[arg(long, env = "FOLDMOLD_CONFIG")]
    pub config: Option<PathBuf>,
}

/// Token subcommands.
#[derive(clap::Subcommand)]
pub enum Command {
    /// Make a token for a person; it is printed once, alone on the last line.
    Create {
        /// The person's name.
        #[arg(long)]
        name: String,
        /// Their role: maker, operator or admin.
        #[arg(long, value_parser = parse_role)]
        role: Role,
        #[command(flatten)]
        store: StoreArgs,
    },
    /// Revoke a person's token.
    Revoke {
        /// The person's name.
        name: String,
        #[command(flatten)]
        store: StoreArgs,
    },
    /// List people and their roles.
    List {
        #[command(flatten)]
        store: StoreArgs,
    },
}

fn parse_role(text: &str) -> Result<Role, String> {
    Role::parse(text).ok_or_else(|| format!("{text:?} is not a role: use maker, operator or admin"))
}

async fn open(args: &StoreArgs) -> anyhow::Result<std::sync::Arc<dyn Store>> {
    let config = super::serve::load(args.config.as_deref(), args.data_dir.clone())?;
    foldmold_daemon::open_store(&config)
        .await
        .with_context(|| format!("opening the store in {}", config.data_dir.display()))
}

/// Runs `foldmold token`.
pub fn run(cmd: Command) -> anyhow::Result<()> {
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?;
    runtime.block_on(async move {
        match cmd {
            Command::Create { name, role, store } => {
                foldmold_daemon::api::check_name(&name).map_err(|e| anyhow::anyhow!("--name: {e}"))?;
                let store = open(&store).await?;
                let token = foldmold_daemon::auth::new_token();
                match store.create_person(&name, role, &foldmold_daemon::auth::hash_token(&token)).await {
                    Ok(p) => {
                        println!("Token for {} ({}). It is shown only this once; keep it secret:", p.name, p.role);
                        println!("{token}");
                        Ok(())
                    }
                    Err(StoreError::PersonExists(_)) => {
                        anyhow::bail!("{name} already has a token; revoke it first with `foldmold token revoke {name}`")
                    }
                    Err(e) => Err(e.into()),
                }
            }
            Command::Revoke { name, store } => {
                let store = open(&store).await?;
                if store.revoke_person(&name).await? {
                    println!("Revoked the token of {name}.");
                    Ok(())
                } else {
                    anyhow::bail!("{name} has no live token")
                }
            }
            Command::List { store } => {
                let store = open(&store).await?;
                for p in store.people().await? {
                    let state = if p.revoked_at.is_some() { "revoked" } else { "live" };
                    println!("{}\t{}\t{state}\t{}", p.name, p.role, p.created_at);
                }
                Ok(())
            }
        }
    })
}

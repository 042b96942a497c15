//! The `foldmold` command: offline pattern making, cutting, device listing and the workshop daemon.

use clap::{Parser, Subcommand};

mod cli;

/// mimalloc instead of the system allocator: making a pattern allocates many small, short-lived vectors, and
/// glibc's malloc and free were 12 % of the instructions of a 5,000-face run (bench/README.md).
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

/// Paper molds from 3D models: unfold a mesh into a cut-ready pattern, cut it, or run the workshop daemon.
#[derive(Parser)]
#[command(name = "foldmold", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Unfold a mesh (OBJ, STL, PLY) into a pattern: JSON, SVG, PDF or PNG by the output's extension.
    Unfold(Box<cli::unfold::Args>),
    /// Cut a pattern (or a mesh) on a Cameo, a GRBL laser or the simulator.
    Cut(cli::cut::Args),
    /// List connected cutters and serial ports.
    Devices(cli::devices::Args),
    /// Run the workshop daemon (REST API, queue, dashboard).
    Serve(cli::serve::Args),
    /// Manage people's access tokens.
    #[command(subcommand)]
    Token(cli::token::Command),
    /// The daemon's pattern maker: one process per job, run by `serve` (not for people).
    #[command(name = "__generate", hide = true)]
    Generate,
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Unfold(args) => cli::unfold::run(*args),
        Command::Cut(args) => cli::cut::run(args),
        Command::Devices(args) => cli::devices::run(args),
        Command::Serve(args) => cli::serve::run(args),
        Command::Token(cmd) => cli::token::run(cmd),
        Command::Generate => return foldmold_daemon::generate::child_main(),
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}

//! The daemon's pattern maker (`foldmold __generate`) as a binary of its own, for the tests that run the daemon
//! inside their own process: they name it as the daemon's `generator`.

#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() -> std::process::ExitCode {
    // `foldmold __generate` is how the daemon runs it; the argument is the same here.
    foldmold_daemon::generate::child_main()
}

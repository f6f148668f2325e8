use clap::Parser;

/// mimalloc instead of glibc malloc: with glibc, the per-shape chain's freed buffers stay
/// in its per-thread arenas and peak RSS grew ~65 KB per shape (20,000 small meshes: 1.35
/// GB); with mimalloc the same build peaks at about 85 MB (README, "Scale-out").
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() {
    let cli = csd::cli::Cli::parse();
    std::process::exit(csd::cli::run(cli));
}

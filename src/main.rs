use clap::Parser;

fn main() {
    let cli = csd::cli::Cli::parse();
    std::process::exit(csd::cli::run(cli));
}

use clap::Parser;

fn main() {
    bounded_heap();
    let cli = csd::cli::Cli::parse();
    std::process::exit(csd::cli::run(cli));
}

/// glibc raises its mmap threshold each time a large block is freed, after which the
/// per-shape solver buffers (~10 MB each) are carved from the heap and not returned, so
/// peak RSS grows with the number of shapes. A fixed 128 KiB threshold keeps large buffers
/// in mmap, returned on free: peak RSS then depends on the mesh size and `--jobs`, not on
/// the dataset size (300 humans: 305 MB → 105 MB).
fn bounded_heap() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt only changes allocator tuning; called before any other thread exists.
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, 128 * 1024);
    }
}

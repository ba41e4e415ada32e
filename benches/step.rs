//! `cargo bench`: the quick throughput and speed-versus-error tables of `rubblepile bench --quick`
//! (a plain harness: medians of repeated runs, printed as Markdown).

fn main() {
    match rubblepile::bench::run(true, |line| eprintln!("{line}")) {
        Ok(report) => print!("{}", rubblepile::bench::markdown(&report)),
        Err(e) => {
            eprintln!("bench failed: {e:#}");
            std::process::exit(1);
        }
    }
}

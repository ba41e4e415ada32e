//! `cargo bench --bench cpu_per_core`: the CPU engine on one thread and on all, on the P16
//! aggregate (the per-core table of `rubblepile bench`). Run benches/lammps_contacts.sh and
//! benches/rebound_gravity.py beside it for the peers' figures on the same machine.
//! `cargo bench --bench cpu_per_core -- --quick floor` runs one case.

fn main() {
    // `--quick`, and optionally words naming the cases to run ("floor", "direct", "full").
    let args: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| a != "--bench")
        .collect();
    let quick = args.iter().any(|a| a == "--quick");
    let only = args
        .iter()
        .find(|a| !a.starts_with("--"))
        .map(String::as_str);
    match rubblepile::bench::per_core::measure(quick, only, |line| eprintln!("{line}")) {
        Ok(rows) => print!("{}", rubblepile::bench::per_core_markdown(&rows)),
        Err(e) => {
            eprintln!("bench failed: {e:#}");
            std::process::exit(1);
        }
    }
}

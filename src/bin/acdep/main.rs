//! `acdep`: command-line entry to the kernel.

mod fmu;
mod forces;
mod plot;
mod resistance;
mod run;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if let Err(message) = run(&args) {
        eprintln!("acdep: {message}");
        std::process::exit(1);
    }
}

fn run(args: &[String]) -> Result<(), String> {
    match args.first().map(String::as_str) {
        Some("--version") => {
            println!("acdep {}", acdep::VERSION);
            Ok(())
        }
        Some("forces") => forces::run(&args[1..]),
        Some("fmu") => fmu::run(&args[1..]),
        Some("resistance") => resistance::run(&args[1..]),
        Some("run") => run::run(&args[1..]),
        Some("flow") => resistance::run_flow(&args[1..]),
        _ => Err("usage: acdep <forces|resistance|flow|run|fmu> [CASE.toml] [options]".into()),
    }
}

//! `motion-analogies`: the app (no arguments) or a headless command.

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match motion_analogies::cli::run(&args) {
        Ok(code) => std::process::exit(code),
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::exit(2);
        }
    }
}

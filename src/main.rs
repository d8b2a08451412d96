fn main() -> std::process::ExitCode {
    galmix::app::cli::main()
}

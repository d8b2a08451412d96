fn main() -> std::process::ExitCode {
    galmix::cli::main()
}

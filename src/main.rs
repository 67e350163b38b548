fn main() {
    std::process::exit(vec_train::cli::main());
}

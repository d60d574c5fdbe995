fn main() {
    let path = std::env::args().nth(1).unwrap_or("scenes/krajewski2012_case_a.toml".into());
    let m = koparka::scene::load(std::path::Path::new(&path), &[]).unwrap();
    let out = koparka::sim::run(&m, &mut koparka::sim::NoObserver).unwrap();
    println!("{}", out.steps);
}

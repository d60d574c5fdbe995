use koparka::sim::{self, Observer, Sample, ReleaseEvent};
struct P(u64);
impl Observer for P {
    fn sample(&mut self, s: &Sample) {
        self.0 += 1;
        if self.0 % 1000 == 0 { println!("t={:.4} holds={} F={:.1} edge={:?} force_cyl={:?}", s.t_s, s.holds, s.contact_force_n, s.edge_m, s.cylinders.iter().take(3).map(|c| c.force_n as i64).collect::<Vec<_>>()); }
    }
    fn release(&mut self, e: &ReleaseEvent) { println!("release {:?}", e); }
}
fn main() {
    let path = std::env::args().nth(1).unwrap();
    let m = koparka::scene::load(std::path::Path::new(&path), &[]).unwrap();
    let out = sim::run(&m, &mut P(0)).unwrap();
    println!("{}", out.releases.len());
}

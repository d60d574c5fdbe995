use koparka::sim::{self, Observer, Sample, ReleaseEvent, ImpactEvent};
struct P;
impl Observer for P {
    fn sample(&mut self, s: &Sample) {
        if s.t_s > 0.05795 && s.t_s < 0.05806 { println!("t={:.6} holds={} F={:.1} edge={:?}", s.t_s, s.holds, s.contact_force_n, s.edge_m); }
    }
    fn impact(&mut self, e: &ImpactEvent) { println!("impact t={} gap={} vn={}", e.t_s, e.gap_m, e.vn_before_m_per_s); }
    fn release(&mut self, e: &ReleaseEvent) { println!("release {:?}", e); }
}
fn main() {
    let m = koparka::scene::load(std::path::Path::new("scenes/trench_wall_mesh.toml"), &[]).unwrap();
    let e = koparka::collision::Edge::new(&m.machine);
    for k in 0..8 { let x = 2.9470 - 0.0001*k as f64; println!("{x} {:?}", e.contact([x, -2.8059], &m.obstacles[0]).unwrap().map(|c| (c.gap_m, c.normal))); }
    sim::run(&m, &mut P).unwrap();
}

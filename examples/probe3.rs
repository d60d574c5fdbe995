use koparka::sim::{self, Observer, Sample};
struct P(Vec<(f64,[f64;3])>);
impl Observer for P { fn sample(&mut self, s: &Sample) { self.0.push((s.t_s, [s.phidot(0), s.phidot(1), s.phidot(2)])); } }
fn main() {
    for c in ["a","b","c"] {
    let m = koparka::scene::load(std::path::Path::new(&format!("scenes/krajewski2012_case_{c}.toml")), &[]).unwrap();
    let mut p = P(vec![]);
    let out = sim::run(&m, &mut p).unwrap();
    let ti = out.impacts[0].t_s;
    for w in [(0.0,0.01),(0.01,0.02),(0.02,0.03),(0.03,0.05),(0.05,0.09)] {
        let mx = |j: usize| p.0.iter().filter(|(t,_)| *t > ti + w.0 && *t <= ti + w.1).map(|(_,v)| v[j].abs()).fold(0.0, f64::max);
        println!("{c} {:?}: boom {:.4} arm {:.4} bucket {:.4}", w, mx(0), mx(1), mx(2));
    }
    }
}

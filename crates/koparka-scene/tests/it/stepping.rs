//! The run loop is compiled twice, portably and for AVX2 (taken where the processor has it): both step every scene to the same bits.

use koparka_model::Model;
use koparka_sim::chain::Chain;
use koparka_sim::mechanism::{General, Mechanism};
use koparka_sim::{self as sim, FromModel, RunOutput, Sample, Simulation};
use koparka_testkit::*;

/// The scene stepped one `Simulation::step` at a time from here, which is compiled without AVX2.
fn by_hand<const N: usize, M: Mechanism<N> + FromModel>(model: &Model) -> Vec<Sample> {
    let mut sim = Simulation::<N, M>::new(model).unwrap();
    let mut seen = Seen::default();
    while !sim.finished() {
        sim.step(&mut seen).unwrap();
    }
    seen.0
}

/// `sim::run`'s states after its first (the start, which stepping by hand does not hand over)
/// against the same run stepped by hand, every field to the bit; the run's totals, for the test
/// to see that the kind of step it meant to compare happened.
fn same_bits(what: &str, model: &Model, hand: Vec<Sample>) -> RunOutput {
    let mut run = Seen::default();
    let out = sim::run(model, &mut run).unwrap();
    assert!(hand.len() > 100, "{what}: {} states", hand.len());
    assert_eq!(run.0.len(), hand.len() + 1, "{what}: states handed over");
    for (k, (a, b)) in run.0[1..].iter().zip(&hand).enumerate() {
        // Debug prints every f64 exactly (shortest round trip), so equal texts are equal bits, -0.0 and NaN included.
        assert_eq!(format!("{a:?}"), format!("{b:?}"), "{what}: state {k} at t = {} s", a.t_s);
    }
    out
}

#[test]
fn the_run_loop_steps_to_the_same_bits_whichever_copy_runs() {
    #[cfg(target_arch = "x86_64")]
    eprintln!("this processor has AVX2: {}", std::is_x86_feature_detected!("avx2"));
    // The planar fast path, through an impact; then holding, releasing and striking again.
    let a = load("krajewski2012_case_a.toml", &[]);
    assert_eq!(same_bits("case a", &a, by_hand::<3, Chain<3>>(&a)).impacts.len(), 1);
    let all = load("krajewski2012_case_a.toml", &["contact.strikes=all", "simulation.duration_s=0.2"]);
    let out = same_bits("case a, every strike", &all, by_hand::<3, Chain<3>>(&all));
    assert!(out.impacts.len() > 1 && out.impacts.iter().any(|i| i.holds), "{} impacts", out.impacts.len());
    // The general tree: the same linkage, and the six-coordinate machine lifting off its supports.
    let tree = load("krajewski2012_case_a.toml", &["simulation.dynamics=tree"]);
    assert_eq!(same_bits("case a on the tree", &tree, by_hand::<3, General<3>>(&tree)).impacts.len(), 1);
    // The kick on tyres: lift-offs, touch-downs and the tipping, each located inside its step.
    let kick = load("wheeled_tipping.toml", &[]);
    let out = same_bits("the kick on tyres", &kick, by_hand::<6, General<6>>(&kick));
    assert!(out.support_events.iter().any(|e| e.kind == koparka_sim::SupportEventKind::LiftOff), "the kick lifts off");
    assert!(out.stability.and_then(|s| s.tipped).is_some(), "and tips the machine");
}

use pkcal_core::find_kind;
use pkcal_sim::generic::*;
fn main() {
    let s = KindScenario::default_of(find_kind("linear-delta").unwrap()).unwrap();
    let r = run(&s).unwrap();
    println!("{:?}", r.calibration_failure);
    let mut s2 = s.clone(); s2.sensor.sigma = vec![0.0;3]; s2.method = Method::Identify; s2.plan.layout = Layout::Random{count:80, seed:5};
    let r = run(&s2).unwrap();
    println!("{:?} {:?}", r.sets[0].after.failures, r.sets[0].after.position);
}

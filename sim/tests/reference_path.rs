//! A sweep's trials share one `ReferencePath`: a trial judged along it is judged exactly as
//! one that computes its own reference, and a path that does not fit the run is not used.

use sim::Scenario;
use sim::run::ReferencePath;
use sim::sweep::{Outcome, draw_factors, judge};

fn scenario(name: &str, overrides: &[&str]) -> Scenario {
    let overrides: Vec<String> = overrides.iter().map(|o| o.to_string()).collect();
    Scenario::load(name, &overrides).expect("scenario loads")
}

/// The outcome's every bit (NaN included), for comparison.
fn bits(o: &Outcome) -> String {
    serde_json::to_string(o).expect("outcome serialises")
}

#[test]
fn a_trial_along_the_shared_path_is_judged_to_the_bit_as_one_computing_its_own() {
    // D in task space (the joint reference is inverse kinematics) and A in joint space.
    for base in [scenario("D", &["duration_s=3.0"]), scenario("A", &["duration_s=3.0"])] {
        let path = ReferencePath::new(&base, None);
        for factors in draw_factors(3, 5, sim::sweep::DEFAULT_FACTOR_RANGE) {
            let trial = base.with_dh_factors(factors.to_array());
            let own = judge(&trial, None).expect("judged");
            assert_eq!(bits(&judge(&trial, Some(&path)).expect("judged")), bits(&own), "{}", base.name);
        }
    }
}

#[test]
fn a_path_shorter_than_the_run_or_of_another_reference_changes_nothing() {
    let d = scenario("D", &["duration_s=2.0"]);
    let own = bits(&judge(&d, None).expect("judged"));
    // The last second is computed.
    let short = ReferencePath::new(&d, Some(1.0));
    assert_eq!(bits(&judge(&d, Some(&short)).expect("judged")), own);
    // A path of a faster circle does not fit D, and is not used: used, it would steer D along
    // the other circle. (Twice as fast, 2 pi rad/s, the waist would pass its 5.3 rad/s speed
    // limit, and the scenario is refused at load.)
    let other = scenario("D", &["duration_s=2.0", "reference.rate_rad_s=4.0"]);
    assert_ne!(other.reference, d.reference);
    let wrong = ReferencePath::new(&other, None);
    assert_eq!(bits(&judge(&d, Some(&wrong)).expect("judged")), own);
    assert_ne!(bits(&judge(&other, None).expect("judged")), own, "the other circle is another run");
}

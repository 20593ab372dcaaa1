//! The records ris ships, embedded in the program so that they work from anywhere.

use super::{Record, csv};

/// The surrogate floor motion's CSV, as committed in `data/surrogate_floor.csv` (made by
/// `ris synth floor`; see the file's header and `data/surrogate_floor.json`).
pub const SURROGATE_CSV: &str = include_str!("../../../data/surrogate_floor.csv");

/// The built-in surrogate floor motion (a stand-in for the paper's VERTEQ-II, which is not
/// public), named "surrogate_floor.csv".
pub fn surrogate() -> Record {
    // the embedded text is fixed at build time and parsed by this module's test
    csv::parse(SURROGATE_CSV, "surrogate_floor.csv").expect("the embedded surrogate record parses")
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_surrogate_is_a_30_s_record_at_100_hz() {
        let r = super::surrogate();
        assert_eq!(r.len(), 3001);
        assert_eq!(r.uniform_dt().map(|d| (d * 1e6).round()), Some(1e4));
        assert!(!r.biaxial);
    }
}

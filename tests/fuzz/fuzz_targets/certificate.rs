//! A region-of-attraction certificate from arbitrary bytes, as `quadstep
//! roa --check` reads it (AnyCertificate), and parse it as each kind too, and re-check it (rebuild the
//! partition from its tree and prove every leaf again). Nothing may panic,
//! abort or allocate without bound; a refused certificate is fine. Seeds:
//! `seeds/certificate`, the certificates of `quadstep roa --boxes 3000
//! --sat-boxes 3000` and `quadstep roa --law lag-aware --boxes 20000
//! --sat-boxes 60000` (small budgets, for speed).
#![no_main]

use libfuzzer_sys::fuzz_target;
use quadstep::study::roa::v3::{LagCertificate, LagSatCertificate, check_lag, check_lag_sat};
use quadstep::study::roa::v2::saturated::{SatCertificate, check_sat};
use quadstep::study::roa::{AnyCertificate, Certificate, check};

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    // As `roa --check` reads it: one type, told apart by its kind.
    if let Ok(c) = AnyCertificate::from_json(text) {
        let _ = c.check();
        let _ = c.differences_from(&quadstep::params::Scenario::paper(), None, 1.0);
    }
    if let Ok(c) = serde_json::from_str::<Certificate>(text) {
        let _ = check(&c);
    }
    if let Ok(c) = serde_json::from_str::<SatCertificate>(text) {
        let _ = check_sat(&c);
    }
    if let Ok(c) = serde_json::from_str::<LagCertificate>(text) {
        let _ = check_lag(&c);
    }
    if let Ok(c) = serde_json::from_str::<LagSatCertificate>(text) {
        let _ = check_lag_sat(&c);
    }
});

//! The response spectrum against the PEER NGA-West2 flatfile's reference spectra for RSN 8883
//! (h1 and h2 at 5% damping, RotD50 at 2% and 5%), with pyrotd's tolerance of 5%.
//!
//! The records are public but not shipped with ris: the test reads them from
//! the directory `$RIS_RECORDS` (the PEER files `RSN8883_*.AT2` and the flatfile extract)
//! and is ignored by default. Run it with
//! `RIS_RECORDS=/path/to/records cargo test --test peer_spectra -- --ignored`.

use ris_core::record::Record;
use ris_core::spectrum::{rotd50, spectrum_of};
use std::io::Read;
use std::path::PathBuf;

fn records_dir() -> PathBuf {
    std::env::var("RIS_RECORDS")
        .map(PathBuf::from)
        .expect("RIS_RECORDS: the directory holding the PEER records")
}

fn gunzip(path: &PathBuf) -> String {
    // the flatfile extract is gzip-compressed; python's gzip is the only tool we can count on
    let out = std::process::Command::new("python3")
        .args([
            "-c",
            "import gzip,sys; sys.stdout.write(gzip.open(sys.argv[1],'rt').read())",
        ])
        .arg(path)
        .output()
        .expect("python3 to read the gzip file");
    let mut s = String::new();
    out.stdout.as_slice().read_to_string(&mut s).unwrap();
    s
}

#[test]
#[ignore = "needs the public PEER records, in the directory $RIS_RECORDS (not shipped)"]
fn spectra_match_the_peer_reference_within_five_percent() {
    let dir = records_dir();
    let refs: serde_json::Value =
        serde_json::from_str(&gunzip(&dir.join("peer_nga_west2.json.gz"))).unwrap();
    let rec = refs
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["rsn"] == 8883)
        .unwrap();
    let periods: Vec<f64> = rec["period"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    // h1 = the first file name's component, h2 the second (as pyrotd's test data lists them)
    let names: Vec<&str> = rec["fnames"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap())
        .collect();
    let r1 = Record::from_file(&dir.join(names[0])).unwrap();
    let r2 = Record::from_file(&dir.join(names[1])).unwrap();
    let a1: Vec<f64> = r1.accel.iter().map(|a| a[0]).collect();
    let a2: Vec<f64> = r2.accel.iter().map(|a| a[0]).collect();
    let g = ris_core::system::G;
    // periods within the usable band of a 200 Hz record (the flatfile goes to 20 s)
    let keep: Vec<usize> = (0..periods.len())
        .filter(|k| periods[*k] >= 0.02 && periods[*k] <= 10.0)
        .collect();
    let ps: Vec<f64> = keep.iter().map(|k| periods[*k]).collect();
    let mut worst: f64 = 0.0;
    for spec in rec["spectra"].as_array().unwrap() {
        let zeta = spec["damping"].as_f64().unwrap();
        let mut checks: Vec<(&str, Vec<f64>)> = Vec::new();
        if spec.get("h1").is_some() {
            checks.push((
                "h1",
                spectrum_of(&r1.time, &a1, zeta, &ps)
                    .iter()
                    .map(|p| p.psa_m_per_s2 / g)
                    .collect(),
            ));
            checks.push((
                "h2",
                spectrum_of(&r2.time, &a2, zeta, &ps)
                    .iter()
                    .map(|p| p.psa_m_per_s2 / g)
                    .collect(),
            ));
        }
        checks.push((
            "rotd50",
            rotd50(&r1.time, &a1, &a2, zeta, &ps)
                .iter()
                .map(|v| v / g)
                .collect(),
        ));
        for (name, ours) in checks {
            let reference: Vec<f64> = spec[name]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_f64().unwrap())
                .collect();
            for (i, k) in keep.iter().enumerate() {
                let rel = (ours[i] - reference[*k]).abs() / reference[*k];
                worst = worst.max(rel);
                assert!(
                    rel < 0.05,
                    "{name} ζ={zeta} T={}: {} vs {} ({rel:.3})",
                    ps[i],
                    ours[i],
                    reference[*k]
                );
            }
        }
    }
    eprintln!("worst relative difference from the PEER reference: {worst:.4}");
}

//! Arbitrary stdin into the CSV filters of `nonexp kernel` and `nonexp transmittance`, run as
//! the binary runs them. The first byte picks the filter; the rest is the input. A filter may
//! stop at a malformed row, but never with an I/O error, and it writes exactly one line per
//! row it took (three fields for `inverse-derivatives`); transmittance is NaN or in [0, 1].
#![no_main]

use std::sync::OnceLock;

use clap::ValueEnum;
use libfuzzer_sys::fuzz_target;
use nonexp_cli::csv_filter::RowError;
use nonexp_cli::kernel_cmd::{self, Function};
use nonexp_cli::transmittance_cmd;
use nonexp_grid::SparseGrid;
use nonexp_simd::march::MarchOptions;

/// A 4^3 grid with empty, thin and dense voxels and every kind of mode.
fn grid() -> &'static SparseGrid {
    static GRID: OnceLock<SparseGrid> = OnceLock::new();
    GRID.get_or_init(|| {
        let sigma: Vec<f32> = (0..64).map(|i| [0.0, 0.5, 4.0, 60.0][i % 4]).collect();
        let gamma: Vec<f32> = (0..64).map(|i| [0.0, 1.0, 0.3][i % 3]).collect();
        SparseGrid::from_dense(4, &sigma, Some(&gamma)).expect("a valid 4^3 grid")
    })
}

/// Input rows the filters take: not blank, not a `#` comment.
fn data_rows(text: &[u8]) -> usize {
    text.split(|&b| b == b'\n')
        .filter(|raw| {
            let t = std::str::from_utf8(raw).map(str::trim).unwrap_or("x");
            !t.is_empty() && !t.starts_with('#')
        })
        .count()
}

fuzz_target!(|data: &[u8]| {
    let Some((&selector, input)) = data.split_first() else {
        return;
    };
    let functions = Function::value_variants();
    let pick = usize::from(selector & 0x3f) % (functions.len() + 2);
    let mut reader = input;
    let mut out: Vec<u8> = Vec::new();
    let result = if let Some(&function) = functions.get(pick) {
        kernel_cmd::filter(function, selector & 0x80 != 0, &mut reader, &mut out)
    } else {
        let options = if pick == functions.len() {
            MarchOptions::exact()
        } else {
            MarchOptions::fixed_step(0.5)
        };
        let options = if selector & 0x40 != 0 { options.exponential() } else { options };
        transmittance_cmd::filter(grid(), options, None, &mut reader, &mut out)
    };
    let text = String::from_utf8(out).expect("filters write UTF-8");
    let lines: Vec<&str> = text.lines().collect();
    match result {
        Ok(()) => assert_eq!(lines.len(), data_rows(input), "one output line per input row"),
        Err(RowError::Input { line, .. }) => {
            assert!(line >= 1);
            assert!(lines.len() < data_rows(input), "a malformed row is not answered");
        }
        Err(RowError::Io(e)) => panic!("an in-memory filter failed with I/O: {e}"),
    }
    for l in lines {
        let fields = if functions.get(pick) == Some(&Function::InverseDerivatives) { 3 } else { 1 };
        assert_eq!(l.split(',').count(), fields, "{l:?}");
        for v in l.split(',') {
            let v: f64 = v.parse().unwrap_or_else(|_| panic!("{v:?} is not a number"));
            if pick >= functions.len() {
                assert!(v.is_nan() || (0.0..=1.0).contains(&v), "transmittance {v}");
            }
        }
    }
});
